mod common;
use common::*;
use layered::*;
#[test]
fn probe() {
    let cc = coated_conductor();
    let n = 300_000;
    let mut pairs = vec![];
    for ti in [10.0, 30.0, 50.0, 70.0] {
        for to in [15.0, 40.0, 65.0] {
            for p in [100.0, 140.0, 180.0] {
                pairs.push((dir(ti, 0.0), dir(to, p)));
            }
        }
    }
    for (wi, wo) in pairs {
        let u = par_eval(&cc, wi, wo, n, 1);
        eprintln!(
            "PROBE {:.0} {:.0} {:.0}: {:.6} {:.6} rsd {:.3}",
            wi[2].acos().to_degrees(),
            wo[2].acos().to_degrees(),
            (wo[1].atan2(wo[0]).to_degrees()),
            u.0[0],
            u.0[1],
            u.1[0] * (n as f64).sqrt() / u.0[0]
        );
    }
}
