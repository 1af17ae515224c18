//! The paper's 1D consistency study: what it must show, asserted on the library and on
//! its CSV output.

use sphlab::study::consistency::{
    self, ConsistencyConfig, Distribution, Function, Region, SplitChoice,
};
use sphlab::{Kernel, Scheme};

/// Exact reproduction: the corrected schemes solve a 2×2 system per particle whose
/// condition number is below 1e3 here, so rounding gives ~1e-14; 1e-10 is the bound the
/// study promises, 1e8 below the errors of sph.
const EXACT: f64 = 1e-10;

fn paper() -> consistency::ConsistencyReport {
    consistency::run(&ConsistencyConfig::default()).expect("the default study is valid")
}

#[test]
fn the_default_study_covers_every_case_of_the_paper() {
    let r = paper();
    // 2 functions × 2 distributions × 2 h factors × 4 kernels × 4 schemes, split per paper
    assert_eq!(r.cases.len(), 128);
    for c in &r.cases {
        assert_eq!(c.samples.len(), 10);
        assert_eq!(c.split, c.scheme != Scheme::Sph);
    }
}

#[test]
fn particle_positions_are_the_papers() {
    let cfg = ConsistencyConfig::default();
    let (x, v, _) = cfg.particles_of(Distribution::Uniform);
    for (k, (x, v)) in x.iter().zip(&v).enumerate() {
        assert!((x - (0.05 + 0.1 * k as f64)).abs() < 1e-15);
        assert!((v - 0.1).abs() < 1e-15);
    }
    let (x, v, len) = cfg.particles_of(Distribution::Nonuniform);
    assert!((x[0] - 0.0314).abs() < 1e-15);
    for (k, v) in v.iter().enumerate() {
        assert!((v - 0.0628 * 1.1f64.powi(k as i32)).abs() < 1e-15);
    }
    // the paper's widths sum to 0.0628 (1.1¹⁰ − 1)/0.1 ≈ 1.0009
    assert!((len - 1.000_86).abs() < 1e-4, "{len}");
}

#[test]
fn fpm_and_kgf_reproduce_both_functions_and_derivatives_everywhere() {
    for c in paper().cases {
        if matches!(c.scheme, Scheme::Fpm | Scheme::Kgf) {
            for s in &c.samples {
                assert!(
                    (s.f_approx - s.f_exact).abs() <= EXACT
                        && (s.df_approx - s.df_exact).abs() <= EXACT,
                    "{} {} {} h={} {}: at x={} ({:?}) f {} vs {}, f′ {} vs {}",
                    c.scheme,
                    c.kernel,
                    c.function.name(),
                    c.h_factor,
                    c.distribution.name(),
                    s.x,
                    s.region,
                    s.f_approx,
                    s.f_exact,
                    s.df_approx,
                    s.df_exact
                );
                assert_eq!(s.used, c.scheme, "no fallback expected");
            }
        }
    }
}

#[test]
fn sph_errs_at_boundaries_and_at_the_discontinuity() {
    // The paper reports SPH value errors "of order 0.1–0.5" there. A truncated support
    // loses about half the kernel mass, so ⟨f⟩ ≈ f/2 at an end: for C0 (f = 1 or 2) and
    // C1 that is 0.1–0.6. We assert the order of magnitude: every case has an error
    // ≥ 0.1 at the boundary and ≥ 0.05 near the jump (where the two sides partly
    // compensate), and none exceeds 1.
    for c in paper().cases.iter().filter(|c| c.scheme == Scheme::Sph) {
        let (bf, _) = c
            .max_errors(Some(Region::Boundary))
            .expect("boundary particles");
        let (df, _) = c
            .max_errors(Some(Region::Discontinuity))
            .expect("jump particles");
        let label = format!(
            "{} {} {} h={}",
            c.kernel,
            c.function.name(),
            c.distribution.name(),
            c.h_factor
        );
        assert!((0.1..1.0).contains(&bf), "{label}: boundary error {bf}");
        assert!(
            (0.05..1.0).contains(&df),
            "{label}: discontinuity error {df}"
        );
    }
}

#[test]
fn dsph_is_exact_for_c0_but_not_for_the_value_of_c1_at_the_boundary() {
    for c in paper().cases.iter().filter(|c| c.scheme == Scheme::Dsph) {
        let label = format!("{} {} h={}", c.kernel, c.distribution.name(), c.h_factor);
        let (ef, ed) = c.max_errors(None).unwrap();
        match c.function {
            Function::C0 => assert!(ef <= EXACT && ed <= EXACT, "{label}: C0 {ef} {ed}"),
            Function::C1 => {
                let (bf, bd) = c.max_errors(Some(Region::Boundary)).unwrap();
                // a one-sided support shifts the normalised value by ~Σ(x_j − x_i)W V:
                // a fraction of h, i.e. ≥ 0.01 here, far above rounding
                assert!(bf > 0.01, "{label}: C1 boundary value error only {bf}");
                // in 1D the CSPM gradient is a weighted mean of difference quotients:
                // exact for a linear function on each side of the split
                assert!(
                    bd <= EXACT && ed <= EXACT,
                    "{label}: C1 derivative {bd} {ed}"
                );
            }
        }
    }
}

#[test]
fn the_split_is_what_makes_corrected_schemes_exact_at_the_jump() {
    let cfg = ConsistencyConfig {
        split: SplitChoice::Both,
        kernels: vec![Kernel::CubicSpline],
        ..Default::default()
    };
    let r = consistency::run(&cfg).unwrap();
    for c in r.cases.iter().filter(|c| c.scheme == Scheme::Fpm) {
        let (df, _) = c.max_errors(Some(Region::Discontinuity)).unwrap();
        if c.split {
            assert!(df <= EXACT);
        } else {
            // a unit jump smeared over the support: an O(0.1–1) error
            assert!(df > 0.05, "fpm without split at the jump: {df}");
        }
    }
}

#[test]
fn beyond_the_paper_jitter_more_particles_other_ratio() {
    let cfg = ConsistencyConfig {
        particles: 40,
        ratio: 1.05,
        first_width: None,
        jitter: 0.6,
        seed: 3,
        discontinuity: 0.37,
        h_factors: vec![1.0, 1.5],
        ..Default::default()
    };
    let r = consistency::run(&cfg).unwrap();
    let (_, _, len) = cfg.particles_of(Distribution::Nonuniform);
    assert!((len - 1.0).abs() < 1e-12, "cells fill [0, 1]");
    for c in r
        .cases
        .iter()
        .filter(|c| matches!(c.scheme, Scheme::Fpm | Scheme::Kgf))
    {
        let (ef, ed) = c.max_errors(None).unwrap();
        assert!(
            ef <= EXACT && ed <= EXACT,
            "{} {}: {ef} {ed}",
            c.scheme,
            c.kernel
        );
    }
}

#[test]
fn invalid_configurations_are_rejected_with_the_option_named() {
    let bad = [
        ConsistencyConfig {
            particles: 1,
            ..Default::default()
        },
        ConsistencyConfig {
            h_factors: vec![1.0, -0.5],
            ..Default::default()
        },
        ConsistencyConfig {
            h_factors: vec![f64::NAN],
            ..Default::default()
        },
        ConsistencyConfig {
            ratio: f64::INFINITY,
            ..Default::default()
        },
        ConsistencyConfig {
            jitter: 1.0,
            ..Default::default()
        },
        ConsistencyConfig {
            discontinuity: 1.5,
            ..Default::default()
        },
        ConsistencyConfig {
            schemes: vec![],
            ..Default::default()
        },
    ];
    let names = [
        "particles",
        "h-factor",
        "h-factor",
        "ratio",
        "jitter",
        "discontinuity",
        "scheme",
    ];
    for (cfg, name) in bad.iter().zip(names) {
        let e = consistency::run(cfg).unwrap_err().to_string();
        assert!(e.contains(&format!("--{name}")), "{e}");
    }
}

#[test]
fn csv_has_exactly_the_promised_columns_and_one_row_per_particle() {
    let r = paper();
    let mut buf = Vec::new();
    r.write_csv(&mut buf).unwrap();
    let text = String::from_utf8(buf).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "function,distribution,h_factor,kernel,scheme,split,x,f_exact,f_approx,df_exact,df_approx"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 128 * 10);
    for row in &rows {
        assert_eq!(row.len(), 11);
        assert!(["c0", "c1"].contains(&row[0]));
        assert!(["uniform", "nonuniform"].contains(&row[1]));
        assert!(Kernel::from_name(row[3]).is_some());
        assert!(Scheme::from_name(row[4]).is_some());
        assert!(["true", "false"].contains(&row[5]));
        for v in &row[6..] {
            v.parse::<f64>().unwrap();
        }
    }
    // the exact columns are the functions themselves
    for row in rows.iter().filter(|r| r[0] == "c1") {
        let x: f64 = row[6].parse().unwrap();
        let fe: f64 = row[7].parse().unwrap();
        assert_eq!(fe, if x < 0.5 { x } else { 2.0 * x });
    }
}

#[test]
fn figures_are_written_per_function_distribution_h_and_kernel() {
    let dir = std::env::temp_dir().join(format!("sphlab-figs-{}", std::process::id()));
    let paths = paper().write_plots(&dir).unwrap();
    assert_eq!(paths.len(), 32);
    let svg = std::fs::read_to_string(dir.join("c1_nonuniform_h1.2_cubic_spline.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("fpm") && svg.contains("exact"));
    // 4 schemes × 10 particles × 2 panels
    assert_eq!(svg.matches("<circle").count(), 80);
    std::fs::remove_dir_all(dir).unwrap();
}
