//! `omnislam-fuzz`: fuzzes one reader of outside data, or all of them
//! briefly (`smoke`), or replays inputs, or writes the seed corpora.
//!
//! ```text
//! omnislam-fuzz list
//! omnislam-fuzz run TARGET [--seconds S] [--execs N] [--out DIR] [--seed N]
//! omnislam-fuzz smoke [--seconds S]          every target S seconds (default 2)
//! omnislam-fuzz replay TARGET FILE...        run inputs once, report verdicts
//! omnislam-fuzz seeds [--samples DIR]        (re)write fuzz/corpus/*/
//! ```
//! Seeds are the committed corpus plus the committed regressions. Exit
//! status 1 when any run failed.

use anyhow::{bail, Context};
use omnislam_fuzz::driver::{self, Budget, Verdict};
use omnislam_fuzz::{corpus_dir, regressions_dir, targets};
use std::path::PathBuf;
use std::time::Duration;

fn flag<T: std::str::FromStr>(args: &[String], name: &str) -> anyhow::Result<Option<T>> {
    match args.iter().position(|a| a == name) {
        None => Ok(None),
        Some(i) => {
            let v = args
                .get(i + 1)
                .with_context(|| format!("{name} needs a value"))?;
            v.parse()
                .map(Some)
                .map_err(|_| anyhow::anyhow!("{name}: cannot read `{v}`"))
        }
    }
}

fn seeds_of(name: &str) -> Vec<(String, Vec<u8>)> {
    let mut s = driver::load_dir(&corpus_dir(name));
    s.extend(driver::load_dir(&regressions_dir(name)));
    s
}

fn print_report(name: &str, r: &driver::Report) {
    println!(
        "{name}: {} execs in {:.1} s ({:.0}/s), {} crashes, {} slow (> {} s), {} over the allocation bound; \
         corpus {}, coverage {}/{} edges, slowest run {:.3} s, peak heap {} KiB",
        r.execs,
        r.seconds,
        r.execs as f64 / r.seconds.max(1e-9),
        r.crashes,
        r.slow,
        driver::HANG_LIMIT.as_secs(),
        r.alloc,
        r.corpus,
        r.covered,
        r.edges,
        r.slowest,
        r.peak_alloc / 1024
    );
    for (v, p) in &r.failures {
        println!("  {}: {v}", p.display());
    }
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out_root: PathBuf =
        flag(&args, "--out")?.unwrap_or_else(|| std::env::temp_dir().join("omnislam-fuzz"));
    let seed: u64 = flag(&args, "--seed")?.unwrap_or(0x5eed);
    match args.first().map(String::as_str) {
        Some("list") => {
            for t in targets::all() {
                println!("{:20} {}", t.name(), t.about());
            }
        }
        Some("run") => {
            let name = args.get(1).context("run TARGET")?;
            let mut t = targets::by_name(name).with_context(|| format!("no target {name}"))?;
            let budget = Budget {
                time: flag::<f64>(&args, "--seconds")?.map(Duration::from_secs_f64),
                execs: flag(&args, "--execs")?,
            };
            if budget.time.is_none() && budget.execs.is_none() {
                bail!("give --seconds or --execs");
            }
            let r = driver::fuzz(&mut *t, seeds_of(name), budget, &out_root.join(name), seed, |r| {
                print_report(name, r)
            })?;
            print_report(name, &r);
            if r.crashes + r.slow + r.alloc > 0 {
                std::process::exit(1);
            }
        }
        Some("smoke") => {
            let secs: f64 = flag(&args, "--seconds")?.unwrap_or(2.0);
            let mut failed = false;
            for mut t in targets::all() {
                let name = t.name();
                let budget = Budget {
                    time: Some(Duration::from_secs_f64(secs)),
                    execs: None,
                };
                let r = driver::fuzz(&mut *t, seeds_of(name), budget, &out_root.join(name), seed, |_| {})?;
                print_report(name, &r);
                failed |= r.crashes + r.slow + r.alloc > 0;
            }
            if failed {
                std::process::exit(1);
            }
        }
        Some("replay") => {
            let name = args.get(1).context("replay TARGET FILE...")?;
            let mut t = targets::by_name(name).with_context(|| format!("no target {name}"))?;
            driver::quiet_panics();
            let mut failed = false;
            for f in &args[2..] {
                let input = std::fs::read(f).with_context(|| f.clone())?;
                let v = driver::run_one(&mut *t, &input);
                println!("{f}: {v:?}");
                failed |= v != Verdict::Ok;
            }
            if failed {
                std::process::exit(1);
            }
        }
        Some("seeds") => {
            let samples = flag::<PathBuf>(&args, "--samples")?
                .or_else(omnislam_sim::samples::samples_dir);
            for t in targets::all() {
                let dir = corpus_dir(t.name());
                std::fs::create_dir_all(&dir)?;
                let seeds = t.seeds(samples.as_deref())?;
                for (file, bytes) in &seeds {
                    std::fs::write(dir.join(file), bytes)?;
                }
                println!("{}: {} seeds in {}", t.name(), seeds.len(), dir.display());
            }
        }
        _ => bail!("usage: omnislam-fuzz list | run TARGET --seconds S | smoke | replay TARGET FILE... | seeds"),
    }
    Ok(())
}
