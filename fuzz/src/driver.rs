//! The fuzz loop: pick a corpus entry, mutate it, run it, judge the run.
//!
//! A run fails when the reader panics, takes longer than the hang limit, or
//! holds more live heap than the target's bound at any point. Failing inputs
//! are written to the output folder (`crash-*`, `slow-*`, `alloc-*`); with
//! coverage, inputs reaching new edges join the corpus (`queue/`). The input
//! being run is also kept in `current` (one positioned write per run), so
//! that an abort no unwinding can catch (a stack overflow) leaves it behind,
//! and a watchdog thread ends a run that never returns.

use crate::alloc_count;
use crate::coverage::Coverage;
use crate::mutate::{mutate, Rng};
use crate::targets::Target;
use std::os::unix::fs::FileExt;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Verdict {
    /// Returned within the limits.
    Ok,
    /// Panicked, with the message.
    Panic(String),
    /// Returned after longer than the hang limit.
    Slow(Duration),
    /// Held more live heap than allowed: peak and bound, bytes.
    Alloc {
        /// Peak live bytes above the start of the run.
        peak: usize,
        /// The target's bound for this input.
        bound: usize,
    },
}

impl Verdict {
    /// The file-name prefix of an input with this verdict.
    pub fn kind(&self) -> &'static str {
        match self {
            Verdict::Ok => "ok",
            Verdict::Panic(_) => "crash",
            Verdict::Slow(_) => "slow",
            Verdict::Alloc { .. } => "alloc",
        }
    }
}

/// A run is a hang when it takes longer than this, twice in a row (once
/// can be the scheduler on a shared machine).
pub const HANG_LIMIT: Duration = Duration::from_secs(1);

/// The watchdog aborts the process when a run exceeds this.
pub const WATCHDOG_LIMIT: Duration = Duration::from_secs(20);

thread_local! {
    static LAST_PANIC: std::cell::RefCell<String> = const { std::cell::RefCell::new(String::new()) };
    static IN_RUN: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Installs a panic hook that records the message instead of printing it
/// (the driver reports it with the input).
pub fn quiet_panics() {
    std::panic::set_hook(Box::new(|info| {
        let loc = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        let msg = if let Some(s) = info.payload().downcast_ref::<&str>() {
            (*s).to_string()
        } else if let Some(s) = info.payload().downcast_ref::<String>() {
            s.clone()
        } else {
            "panic".to_string()
        };
        if !IN_RUN.with(|r| r.get()) {
            eprintln!("omnislam-fuzz: panic outside a run: {msg}{loc}");
        }
        LAST_PANIC.with(|p| *p.borrow_mut() = format!("{msg}{loc}"));
    }));
}

/// Runs one input through `target` and judges it.
pub fn run_one(target: &mut dyn Target, input: &[u8]) -> Verdict {
    let bound = target.alloc_bound(input.len());
    let base = alloc_count::reset_peak();
    let t0 = Instant::now();
    IN_RUN.with(|r| r.set(true));
    let r = catch_unwind(AssertUnwindSafe(|| target.run(input)));
    IN_RUN.with(|r| r.set(false));
    let took = t0.elapsed();
    let peak = alloc_count::peak_above(base);
    if r.is_err() {
        return Verdict::Panic(LAST_PANIC.with(|p| p.borrow().clone()));
    }
    if peak > bound {
        return Verdict::Alloc { peak, bound };
    }
    if took > HANG_LIMIT {
        // Confirm on a second run: on a loaded machine a preempted run can
        // take a second of wall clock; a real hang takes it again.
        let t1 = Instant::now();
        IN_RUN.with(|r| r.set(true));
        let again = catch_unwind(AssertUnwindSafe(|| target.run(input)));
        IN_RUN.with(|r| r.set(false));
        let took_again = t1.elapsed();
        if again.is_ok() && took_again > HANG_LIMIT {
            return Verdict::Slow(took.min(took_again));
        }
    }
    Verdict::Ok
}

/// How long a campaign runs.
#[derive(Clone, Copy, Debug)]
pub struct Budget {
    /// Stop after this long.
    pub time: Option<Duration>,
    /// Stop after this many runs.
    pub execs: Option<u64>,
}

/// What a campaign did.
#[derive(Clone, Debug, Default)]
pub struct Report {
    /// Runs made (seeds included).
    pub execs: u64,
    /// Wall-clock time, seconds.
    pub seconds: f64,
    /// Failing runs, by kind.
    pub crashes: u64,
    /// Runs over the hang limit.
    pub slow: u64,
    /// Runs over the allocation bound.
    pub alloc: u64,
    /// Corpus size at the end.
    pub corpus: usize,
    /// Edges instrumented (0 without coverage).
    pub edges: usize,
    /// Edges covered.
    pub covered: usize,
    /// The slowest run, seconds.
    pub slowest: f64,
    /// The largest peak of live heap of a run, bytes.
    pub peak_alloc: usize,
    /// The first failures: verdict and the file written.
    pub failures: Vec<(String, PathBuf)>,
}

/// Loads every file of `dir` (none when it does not exist).
pub fn load_dir(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.path().is_file())
        .filter_map(|e| {
            let bytes = std::fs::read(e.path()).ok()?;
            Some((e.file_name().to_string_lossy().into_owned(), bytes))
        })
        .collect();
    out.sort();
    out
}

/// Watchdog state shared with the run loop: when the current run started
/// (ns since the campaign started, 0 when none runs).
struct Watch {
    started_ns: AtomicU64,
}

/// Fuzzes `target` from `seeds` within `budget`, writing failures (and with
/// coverage the growing corpus) under `out`. `seed` seeds the mutations.
pub fn fuzz(
    target: &mut dyn Target,
    seeds: Vec<(String, Vec<u8>)>,
    budget: Budget,
    out: &Path,
    seed: u64,
    mut progress: impl FnMut(&Report),
) -> std::io::Result<Report> {
    std::fs::create_dir_all(out)?;
    quiet_panics();
    let current = Arc::new(Mutex::new(
        std::fs::OpenOptions::new()
            .create(true)
            .truncate(true)
            .read(true)
            .write(true)
            .open(out.join("current"))?,
    ));
    let watch = Arc::new(Watch {
        started_ns: AtomicU64::new(0),
    });
    let t_start = Instant::now();
    {
        let watch = Arc::clone(&watch);
        let out = out.to_path_buf();
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_millis(500));
            let s = watch.started_ns.load(Ordering::Relaxed);
            let now = t_start.elapsed().as_nanos() as u64;
            if s != 0 && now.saturating_sub(s) > WATCHDOG_LIMIT.as_nanos() as u64 {
                let _ = std::fs::copy(out.join("current"), out.join("hang-watchdog"));
                eprintln!(
                    "omnislam-fuzz: a run took over {} s: input kept in {}",
                    WATCHDOG_LIMIT.as_secs(),
                    out.join("hang-watchdog").display()
                );
                std::process::exit(3);
            }
        });
    }
    let mut cov = Coverage::new();
    let mut rng = Rng::new(seed);
    let mut report = Report::default();
    let mut corpus: Vec<Vec<u8>> = Vec::new();
    let max_len = target.max_len();
    let dict = target.dict();
    let queue = out.join("queue");
    if cov.available() {
        std::fs::create_dir_all(&queue)?;
    }
    let judge = |input: &[u8],
                 report: &mut Report,
                 cov: &mut Coverage,
                 target: &mut dyn Target|
     -> std::io::Result<(Verdict, bool)> {
        {
            let f = current.lock().unwrap_or_else(|e| e.into_inner());
            f.set_len(input.len() as u64)?;
            f.write_all_at(input, 0)?;
        }
        cov.clear();
        watch
            .started_ns
            .store(t_start.elapsed().as_nanos() as u64 | 1, Ordering::Relaxed);
        let t0 = Instant::now();
        let base = alloc_count::reset_peak();
        let verdict = run_one(target, input);
        let peak = alloc_count::peak_above(base);
        watch.started_ns.store(0, Ordering::Relaxed);
        report.slowest = report.slowest.max(t0.elapsed().as_secs_f64());
        report.peak_alloc = report.peak_alloc.max(peak);
        report.execs += 1;
        let new = cov.merge();
        if verdict != Verdict::Ok {
            match verdict {
                Verdict::Panic(_) => report.crashes += 1,
                Verdict::Slow(_) => report.slow += 1,
                Verdict::Alloc { .. } => report.alloc += 1,
                Verdict::Ok => {}
            }
            if report.failures.len() < 20 {
                let path = out.join(format!("{}-{:016x}", verdict.kind(), fnv(input)));
                std::fs::write(&path, input)?;
                report.failures.push((format!("{verdict:?}"), path));
            }
        }
        Ok((verdict, new))
    };
    for (_, s) in &seeds {
        let (v, _) = judge(s, &mut report, &mut cov, target)?;
        if v == Verdict::Ok {
            corpus.push(s.clone());
        }
    }
    if corpus.is_empty() {
        corpus.push(Vec::new());
    }
    let mut last_progress = Instant::now();
    loop {
        if budget.execs.is_some_and(|n| report.execs >= n)
            || budget.time.is_some_and(|t| t_start.elapsed() >= t)
        {
            break;
        }
        let pick = if rng.one_in(3) {
            // Favour what coverage found most recently.
            corpus.len() - 1 - rng.below(corpus.len().min(8))
        } else {
            rng.below(corpus.len())
        };
        let other = corpus[rng.below(corpus.len())].clone();
        let mut input = corpus[pick].clone();
        mutate(&mut rng, &mut input, max_len, dict, &other);
        let (v, new) = judge(&input, &mut report, &mut cov, target)?;
        if new && v == Verdict::Ok {
            std::fs::write(
                queue.join(format!("{:06}-{:016x}", corpus.len(), fnv(&input))),
                &input,
            )?;
            corpus.push(input);
        }
        if last_progress.elapsed() > Duration::from_secs(10) {
            last_progress = Instant::now();
            report.seconds = t_start.elapsed().as_secs_f64();
            report.corpus = corpus.len();
            report.edges = cov.edges();
            report.covered = cov.covered();
            progress(&report);
        }
    }
    report.seconds = t_start.elapsed().as_secs_f64();
    report.corpus = corpus.len();
    report.edges = cov.edges();
    report.covered = cov.covered();
    Ok(report)
}

/// FNV-1a of `bytes` (names failing inputs).
pub fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}
