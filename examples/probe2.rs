use sphlab::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mut s = Scene::builtin(&args[1]).unwrap();
    if args.len() > 3 && args[3] == "nost" { s.file.physics.surface_tension = None; }
    if args.len() > 4 { s.file.physics.free_surface_pressure = args[4] == "fs"; }
    let scheme = Scheme::from_name(&args[2]).unwrap();
    let mut sim = Simulation::new(&s, Overrides { scheme: Some(scheme), ..Default::default() });
    for k in 0..400 {
        let r = sim.step();
        if k % 20 == 0 || r.is_err() {
            let f = sim.frame();
            let vmax = f.velocity.iter().map(|v| v.norm()).fold(0.0, f64::max);
            let (imax, pmax) = f.pressure.iter().enumerate().fold((0, f64::MIN), |a, (i, &p)| if p > a.1 { (i, p) } else { a });
            let pmin = f.pressure.iter().cloned().fold(f64::MAX, f64::min);
            println!("step {k} t={:.3e} vmax={vmax:.3e} pmax={pmax:.1} at r={:.3e} (surf {}) pmin={pmin:.1} p_int={:?} κ={:?}", f.time, f.position[imax].norm(), f.free_surface[imax], f.metrics.interior_pressure, f.metrics.mean_surface_curvature);
        }
        if let Err(e) = r { println!("{e}"); break; }
    }
}
