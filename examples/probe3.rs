use sphlab::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let s = Scene::builtin(&args[1]).unwrap();
    let scheme = Scheme::from_name(&args[2]).unwrap();
    let nsteps: usize = args[3].parse().unwrap();
    let mut sim = Simulation::new(&s, Overrides { scheme: Some(scheme), ..Default::default() });
    for _ in 0..nsteps { if let Err(e) = sim.step() { println!("{e}"); break; } }
    let f = sim.frame();
    let mut idx: Vec<usize> = (0..f.len()).filter(|&i| f.curvature[i].is_finite()).collect();
    idx.sort_by(|&a, &b| f.curvature[b].abs().total_cmp(&f.curvature[a].abs()));
    for &i in idx.iter().take(12) {
        println!("i={i} r={:.4e} θ={:.3} κ={:.0} surf={} p={:.1} v={:.3e}", f.position[i].norm(), f.position[i].y.atan2(f.position[i].x), f.curvature[i], f.free_surface[i], f.pressure[i], f.velocity[i].norm());
    }
    let k: Vec<f64> = idx.iter().filter(|&&i| f.free_surface[i]).map(|&i| f.curvature[i]).collect();
    println!("surface n={} mean {:.0}", k.len(), k.iter().sum::<f64>()/k.len() as f64);
}
