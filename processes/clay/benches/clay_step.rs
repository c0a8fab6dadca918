//! One deformation step (contact + direct FFD + local surface update) of a fingertip press, at
//! 4×4, 8×8 and 16×16 quads per face and 1 and 2 subdivision levels.

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion};
use handclay_clay::benchmark::Scenario;
use handclay_geometry::hand::HandModel;

fn step(c: &mut Criterion) {
    let model = HandModel::default_adult();
    let mut g = c.benchmark_group("clay_step");
    for per_face in [4, 8, 16] {
        for levels in [1, 2] {
            let sc = Scenario::press(&model, per_face, levels).expect("scenario");
            let id = BenchmarkId::from_parameter(format!("{per_face}x{per_face}/L{levels}"));
            g.bench_with_input(id, &sc, |b, sc| {
                b.iter_batched(
                    || sc.clone(),
                    |mut s| s.run().expect("step"),
                    BatchSize::LargeInput,
                )
            });
        }
    }
    g.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
