use bodycal_core::*;
fn main() {
    let paths: Vec<String> =
        ["131_01", "131_02", "131_03"].iter().map(|n| format!("/work/main/data/cmu/{n}.bvh")).collect();
    let motion = simulate::read_motions(&paths).unwrap();
    let noise = std::env::args().nth(1).unwrap_or("clean".into());
    let (take, _truth) = simulate::simulate(
        &motion,
        &simulate::SimulateOptions { noise: simulate::NoiseLevel::parse(&noise).unwrap(), ..Default::default() },
    )
    .unwrap();
    let t = template::Template::default_template();
    let cal = calibration::calibrate(&take, &t, &Default::default()).unwrap();
    let mut ro = relax::RelaxOptions::default();
    ro.steps = 1;
    let model = relax::Model::new(&cal, &ro);
    println!("dt {}", model.dt);
    let nb = model.bone_count();
    let mut fixed = vec![math::Pose::IDENTITY; nb];
    let f = 1000;
    model.fixed_state(&take, f, &mut fixed);
    let mut state = fixed.clone();
    let mut sc = model.scratch();
    for step in 0..3000 {
        let e = model.energy(&fixed, &state);
        let prev = state.clone();
        model.relax_frame(&fixed, &mut state, &mut sc);
        let mv: f64 = prev.iter().zip(&state).map(|(a, b)| (a.t - b.t).length()).fold(0.0, f64::max);
        if step % 100 == 0 || step < 5 {
            println!("{step} E {e:.6e} move {mv:.3e}");
        }
    }
}
