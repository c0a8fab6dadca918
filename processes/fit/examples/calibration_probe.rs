// Temporary development probe (not committed).
use handclay_carve::{CarveConfig, Carver, Octree, VoxelModel};
use handclay_config::hand::HandSpec;
use handclay_fit::fitter::Fitter;
use handclay_fit::shape::evidence::{evidence, ShapeBelief};
use handclay_fit::shape::joint::{solve, JointFrame, JointOptions};
use handclay_fit::silhouette::Silhouettes;
use handclay_fit::voxels::CarvedField;
use handclay_fit::{FitOptions, Observation};
use handclay_geometry::hand::random::{PoseKind, PoseSampler, Workspace};
use handclay_geometry::hand::shape::{self, Shape};
use handclay_geometry::hand::HandModel;
use handclay_geometry::rng::Rng;
use handclay_geometry::sim::{fully_in_view, SimRig};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scale: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(0.88);
    let seed: u64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(1);
    let nframes: usize = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(8);
    let rig = handclay_config::rig::RigFile::load_or_named("thesis4").unwrap();
    let cams = handclay_geometry::camera::rig_cameras(&rig).unwrap();
    let base = HandSpec::default_adult();
    let shipped = HandModel::new(base.clone());
    let mut st = Shape::default();
    st.0[0] = scale.ln();
    let mut rng = Rng::new(seed);
    if args.get(4).is_some() {
        st = shape::random_shape(&shape::Spread::default(), &mut rng);
        st.0[0] = scale.ln();
    }
    let truth_spec = shape::apply(&base, &st);
    let truth_model = shipped.with_spec(truth_spec.clone());
    let sampler = PoseSampler::new(&truth_model, Workspace::default());
    let mut sim = SimRig::new(&truth_model, cams.clone(), 2);
    let mut carver = Carver::new(&cams, CarveConfig::default()).unwrap();
    let fitter = Fitter::new(&shipped, FitOptions::default()).unwrap();
    let mut sils = Vec::new();
    let mut truths = Vec::new();
    let mut fields = Vec::new();
    let kinds = [PoseKind::Mixed, PoseKind::Small, PoseKind::Grasp, PoseKind::Extreme];
    while sils.len() < nframes {
        let k = kinds[sils.len() % 4];
        let Some(d) = sampler.draw(k, &mut rng) else { continue };
        let mut masks = Vec::new();
        sim.render(&truth_model, &d.pose, &mut masks);
        if !fully_in_view(&masks, 2) { continue; }
        carver.set_silhouettes(&masks).unwrap();
        let mut oct = Octree::default();
        carver.carve_into(&mut oct).unwrap();
        let mut vm = VoxelModel::default();
        vm.update(oct, handclay_carve::DEFAULT_MAX_GRID_CELLS).unwrap();
        sils.push(Silhouettes::new(&cams, &masks));
        truths.push(d.pose);
        fields.push(vm);
    }
    let err = |spec: &HandSpec, est: &handclay_geometry::hand::HandPose, t: &handclay_geometry::hand::HandPose| {
        let a = shape::keypoints(spec, &est.dof);
        let b = shape::keypoints(&truth_spec, &t.dof);
        a.iter().zip(&b).map(|(p, q)| (p - q).norm()).sum::<f64>() / 25.0
    };
    let t0 = Instant::now();
    let obs: Vec<Observation> = Vec::new();
    let fields_c: Vec<CarvedField> = fields.iter().map(CarvedField::new).collect();
    let mut obs = obs;
    for (f, sil) in fields_c.iter().zip(&sils) { obs.push(Observation { field: f, silhouettes: Some(sil) }); }
    let cal = handclay_fit::shape::calibrate::calibrate(&shipped, &obs, &Default::default()).unwrap();
    println!("calibrate: {:.0} ms, rounds {}, iterations {}", t0.elapsed().as_secs_f64()*1e3, cal.rounds, cal.iterations);
    for (i, f) in cal.frames.iter().enumerate() {
        println!("frame {i}: err {:.2} mm cost {:.1} unexpl {:.3} spur {:.3} used {} searches {}", err(&cal.spec, &f.pose, &truths[i]), f.cost, f.unexplained, f.spurious, f.used, f.searches);
    }
    let dims = handclay_fit::shape::dimensions::dimensions(&base, &cal.shape, &cal.covariance, &cal.constrained);
    let truth_dims = shape::dimensions(&base, &truth_spec);
    for (d, t) in dims.iter().zip(truth_dims) {
        println!("{:18} {:8.3} ± {:6.3} {}  true {:8.3} err {:+.3} {}", d.name, d.value, d.sigma, d.unit, t, d.value - t, if d.constrained { "" } else { "NOT CONSTRAINED" });
    }
    // Other poses fitted with the calibrated hand vs exact vs shipped.
    let cal_model = shipped.with_spec(cal.spec.clone());
    let fc = Fitter::new(&cal_model, FitOptions::default()).unwrap();
    let fe = Fitter::new(&truth_model, FitOptions::default()).unwrap();
    let fs = Fitter::new(&shipped, FitOptions::default()).unwrap();
    let mut ec = Vec::new(); let mut ee = Vec::new(); let mut es = Vec::new();
    let mut rng2 = Rng::new(seed ^ 0xabc);
    let mut n = 0;
    while n < 12 {
        let k = kinds[n % 4];
        let Some(d) = sampler.draw(k, &mut rng2) else { continue };
        let mut masks = Vec::new();
        sim.render(&truth_model, &d.pose, &mut masks);
        if !fully_in_view(&masks, 2) { continue; }
        carver.set_silhouettes(&masks).unwrap();
        let mut oct = Octree::default();
        carver.carve_into(&mut oct).unwrap();
        let mut vm = VoxelModel::default();
        vm.update(oct, handclay_carve::DEFAULT_MAX_GRID_CELLS).unwrap();
        let sil = Silhouettes::new(&cams, &masks);
        let field = CarvedField::new(&vm);
        let o = Observation { field: &field, silhouettes: Some(&sil) };
        let rc = fc.fit_from_scratch(&o).unwrap();
        let re = fe.fit_from_scratch(&o).unwrap();
        let rs = fs.fit_from_scratch(&o).unwrap();
        ec.push((err(&cal.spec, &rc.pose, &d.pose), rc.lost.is_some()));
        ee.push((err(&truth_spec, &re.pose, &d.pose), re.lost.is_some()));
        es.push((err(&base, &rs.pose, &d.pose), rs.lost.is_some()));
        n += 1;
    }
    let med = |v: &Vec<(f64,bool)>| { let mut x: Vec<f64> = v.iter().map(|a| a.0).collect(); x.sort_by(f64::total_cmp); (x[x.len()/2], x[(x.len()*9)/10], v.iter().filter(|a| a.1).count()) };
    println!("calibrated {:?}\nexact {:?}\nshipped {:?}", med(&ec), med(&ee), med(&es));
    println!("calibrated all: {:?}", ec.iter().map(|a| format!("{:.2}{}", a.0, if a.1 {"L"} else {""})).collect::<Vec<_>>());
    println!("shipped all: {:?}", es.iter().map(|a| format!("{:.2}{}", a.0, if a.1 {"L"} else {""})).collect::<Vec<_>>());
}
