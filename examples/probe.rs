use sphlab::*;
fn main() {
    let mut s = Scene::builtin("oscillating_droplet").unwrap();
    if let scene::FluidShape::Circle { amplitude, .. } = &mut s.file.fluid[0] { *amplitude = 0.0; }
    for scheme in Scheme::ALL {
        let mut sim = Simulation::new(&s, Overrides { scheme: Some(scheme), ..Default::default() });
        let f = sim.frame();
        let r = s.equivalent_radius();
        let ks: Vec<f64> = (0..f.len()).filter(|&i| f.free_surface[i]).map(|i| f.curvature[i]).collect();
        let band = f.curvature.iter().filter(|k| k.is_finite()).count();
        let surf = f.free_surface.iter().filter(|&&b| b).count();
        println!("{scheme}: 1/R = {:.1}, surface {} band {} mean κ(surface) = {:.1}  metrics {:?}", 1.0/r, surf, band,
            ks.iter().sum::<f64>()/ks.len() as f64, f.metrics.mean_surface_curvature);
        // print a radial profile of curvature
        let mut prof: Vec<(f64,f64)> = (0..f.len()).filter(|&i| f.curvature[i].is_finite()).map(|i| (f.position[i].norm(), f.curvature[i])).collect();
        prof.sort_by(|a,b| b.0.total_cmp(&a.0));
        for p in prof.iter().step_by(prof.len()/8) { print!("({:.3e},{:.0}) ", p.0, p.1); }
        println!();
    }
}
