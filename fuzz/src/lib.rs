//! Property-based fuzzing of handclay's parsers on stable Rust (issue 12, "Bad input"): every
//! parser given any input returns a clear error or a value it promises, never a panic, a hang
//! or a huge allocation.
//!
//! [`check`] runs one property with proptest under a fixed, printed seed, so CI is
//! reproducible and `scripts/fuzz.sh` can loop the same test binaries with fresh seeds:
//!
//! - `HANDCLAY_FUZZ_CASES`: cases per property (default: the property's own, sized so the whole
//!   suite takes seconds in CI);
//! - `HANDCLAY_FUZZ_SEED`: the base seed, decimal or `0x` hex (default [`DEFAULT_SEED`]); each
//!   property mixes its name in, so properties draw different inputs from one seed;
//! - `HANDCLAY_FUZZ_HANG_S`: a case running this long aborts the process, printing the input
//!   (default 60; proptest's own timeout needs fork, which stable CI does without);
//! - `HANDCLAY_FUZZ_SLOW_MS`: a case finishing after this long fails and is shrunk (default
//!   5000): a parser that slow on a small input is a bug even when it terminates;
//! - `HANDCLAY_FUZZ_LAST_INPUT`: a file each input is written to before it runs, for a process
//!   that dies where no panic can be caught (a failed allocation aborts): `scripts/fuzz.sh`
//!   replays a crashed property with it to show the input that killed it.
//!
//! Each property prints one line to stderr, `fuzz-result NAME ok|FAILED CASES ACCEPTED SEED`,
//! which `scripts/fuzz.sh` tabulates; a failure panics with the seed and the minimal input.

pub mod bytes;
pub mod toml_text;

pub use proptest;

use proptest::strategy::Strategy;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestError, TestRng, TestRunner};
use std::cell::{Cell, RefCell};
use std::fmt::Debug;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Mutex, Once};
use std::time::{Duration, Instant};

/// The seed CI runs with when `HANDCLAY_FUZZ_SEED` is unset ("HCFZ", issue 12).
pub const DEFAULT_SEED: u64 = 0x4843_465a_0000_0012;

/// What a run of one property did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Report {
    /// Inputs tried (all passed).
    pub cases: u64,
    /// Of those, the inputs the parser accepted (a mutator that never reaches `Ok` tests only
    /// the first error path: the count shows it does).
    pub accepted: u64,
    pub seed: u64,
}

impl Report {
    /// Fails when a mutator of a valid input never got one accepted over a fair number of
    /// cases: its property would then test only the first error path.
    pub fn expect_accepted(&self, what: &str) {
        assert!(
            self.cases < 100 || self.accepted > 0,
            "{what}: none of {} mutated inputs was accepted (seed {:#x})",
            self.cases,
            self.seed
        );
    }
}

struct Settings {
    cases: u32,
    seed: u64,
    hang: Duration,
    slow: Duration,
    last_input: Option<std::path::PathBuf>,
}

fn env_number(name: &str) -> Option<u64> {
    let v = std::env::var(name).ok()?;
    let t = v.trim().replace('_', "");
    let n = match t.strip_prefix("0x").or_else(|| t.strip_prefix("0X")) {
        Some(hex) => u64::from_str_radix(hex, 16),
        None => t.parse::<u64>(),
    };
    // A typo must not silently fall back to the defaults.
    Some(n.unwrap_or_else(|e| panic!("{name}={v}: expected a number ({e})")))
}

fn settings(default_cases: u32) -> Settings {
    let cases =
        env_number("HANDCLAY_FUZZ_CASES").map_or(default_cases, |n| n.min(u32::MAX as u64) as u32);
    Settings {
        cases: cases.max(1),
        seed: env_number("HANDCLAY_FUZZ_SEED").unwrap_or(DEFAULT_SEED),
        hang: Duration::from_secs(env_number("HANDCLAY_FUZZ_HANG_S").unwrap_or(60).max(1)),
        slow: Duration::from_millis(env_number("HANDCLAY_FUZZ_SLOW_MS").unwrap_or(5000).max(1)),
        last_input: std::env::var_os("HANDCLAY_FUZZ_LAST_INPUT").map(Into::into),
    }
}

/// SplitMix64: spreads the base seed and the property's name over ChaCha's 32 seed bytes.
fn seed_bytes(seed: u64, name: &str) -> [u8; 32] {
    let mut s = name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    }) ^ seed;
    let mut out = [0u8; 32];
    for chunk in out.chunks_exact_mut(8) {
        s = s.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        chunk.copy_from_slice(&(z ^ (z >> 31)).to_le_bytes());
    }
    out
}

thread_local! {
    /// Set while a case runs on this thread: its panics are expected findings, reported once
    /// with the minimal input instead of once per shrinking step.
    static IN_CASE: Cell<bool> = const { Cell::new(false) };
    static LAST_PANIC: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// A panic hook that records (rather than prints) panics inside cases, keeping their location,
/// which proptest's own report leaves out. Other threads' panics print as before.
fn install_hook() {
    static HOOK: Once = Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if IN_CASE.with(|c| c.get()) {
                let msg = info
                    .payload()
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| info.payload().downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "(non-string panic)".into());
                let at = info
                    .location()
                    .map(|l| format!(" at {}:{}", l.file(), l.line()))
                    .unwrap_or_default();
                LAST_PANIC.with(|p| *p.borrow_mut() = Some(format!("panicked{at}: {msg}")));
            } else {
                previous(info);
            }
        }));
    });
}

/// Runs `test` on inputs drawn from `strategy`: `default_cases` of them unless
/// `HANDCLAY_FUZZ_CASES` says otherwise. `test` returns whether the parser accepted the input
/// (errors are fine; panics, failed `prop_assert!`s and slow cases are not). Panics with the
/// seed and the minimal failing input when the property fails.
pub fn check<S>(
    name: &str,
    default_cases: u32,
    strategy: S,
    test: impl Fn(S::Value) -> Result<bool, TestCaseError>,
) -> Report
where
    S: Strategy,
    S::Value: Debug + Send,
{
    install_hook();
    let set = settings(default_cases);
    let config = Config {
        cases: set.cases,
        // Inputs are reproduced from the printed seed: no regression files in the source tree.
        failure_persistence: None,
        max_shrink_iters: 10_000,
        max_shrink_time: 120_000,
        ..Config::default()
    };
    let rng = TestRng::from_seed(RngAlgorithm::ChaCha, &seed_bytes(set.seed, name));
    let mut runner = TestRunner::new_with_rng(config, rng);
    eprintln!(
        "fuzz {name}: {} cases, seed {:#x}{}",
        set.cases,
        set.seed,
        if set.seed == DEFAULT_SEED {
            " (default)"
        } else {
            ""
        }
    );

    // The watchdog: milliseconds since `t0` at which the running case began (0: none runs),
    // and a copy of its input to print should it never return.
    let t0 = Instant::now();
    let started = AtomicU64::new(0);
    let current: Mutex<Option<String>> = Mutex::new(None);
    let done = AtomicBool::new(false);
    let (cases, accepted) = (AtomicU64::new(0), Cell::new(0u64));
    let result = std::thread::scope(|scope| {
        let watchdog = scope.spawn(|| {
            while !done.load(Ordering::Relaxed) {
                std::thread::park_timeout(Duration::from_millis(100));
                let s = started.load(Ordering::Relaxed);
                let running = (t0.elapsed().as_millis() as u64).saturating_sub(s);
                if s != 0 && running > set.hang.as_millis() as u64 {
                    let input = current.lock().map(|c| c.clone()).unwrap_or(None);
                    eprintln!(
                        "fuzz-result {name} FAILED {} {} {:#x}\nfuzz {name}: HUNG: a case ran over {} s (HANDCLAY_FUZZ_HANG_S); seed {:#x}; input: {}",
                        cases.load(Ordering::Relaxed), 0, set.seed, set.hang.as_secs(), set.seed,
                        input.unwrap_or_default()
                    );
                    std::process::abort();
                }
            }
        });
        let r = runner.run(&strategy, |value| {
            let input = format!("{value:?}");
            if let Some(p) = &set.last_input {
                let _ = std::fs::write(p, &input);
            }
            if let Ok(mut c) = current.lock() {
                *c = Some(input);
            }
            cases.fetch_add(1, Ordering::Relaxed);
            started.store((t0.elapsed().as_millis() as u64).max(1), Ordering::Relaxed);
            let t = Instant::now();
            IN_CASE.with(|c| c.set(true));
            let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| test(value)));
            IN_CASE.with(|c| c.set(false));
            started.store(0, Ordering::Relaxed);
            let outcome = match outcome {
                Ok(o) => o,
                Err(_) => Err(TestCaseError::fail(
                    LAST_PANIC
                        .with(|p| p.borrow_mut().take())
                        .unwrap_or_else(|| "panicked".into()),
                )),
            };
            let took = t.elapsed();
            match outcome {
                Ok(_) if took > set.slow => Err(TestCaseError::fail(format!(
                    "took {:.1} ms, over HANDCLAY_FUZZ_SLOW_MS = {} ms: too slow for a parser",
                    took.as_secs_f64() * 1e3,
                    set.slow.as_millis()
                ))),
                Ok(ok) => {
                    accepted.set(accepted.get() + ok as u64);
                    Ok(())
                }
                Err(e) => Err(e),
            }
        });
        done.store(true, Ordering::Relaxed);
        watchdog.thread().unpark();
        r
    });
    match result {
        Ok(()) => {
            eprintln!(
                "fuzz-result {name} ok {} {} {:#x}",
                cases.load(Ordering::Relaxed),
                accepted.get(),
                set.seed
            );
            Report {
                cases: cases.load(Ordering::Relaxed),
                accepted: accepted.get(),
                seed: set.seed,
            }
        }
        Err(e) => {
            eprintln!(
                "fuzz-result {name} FAILED {} {} {:#x}",
                cases.load(Ordering::Relaxed),
                accepted.get(),
                set.seed
            );
            let (why, input) = match e {
                TestError::Fail(why, input) => (why.to_string(), format!("{input:?}")),
                TestError::Abort(why) => (why.to_string(), "(none: the run was aborted)".into()),
            };
            panic!(
                "fuzz {name}: FAILED: {why}\n  minimal input: {input}\n  seed: {:#x} \
                 (HANDCLAY_FUZZ_SEED={:#x} HANDCLAY_FUZZ_CASES={} reproduces it)",
                set.seed, set.seed, set.cases
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_panic_fails_the_property_with_its_minimal_input_and_seed() {
        let r = std::panic::catch_unwind(|| {
            check("self_test_panic", 200, 0u32..1000, |v| {
                assert!(v < 500, "too big");
                Ok(true)
            })
        });
        let msg = *r.unwrap_err().downcast::<String>().unwrap();
        assert!(
            msg.contains("too big") && msg.contains("src/lib.rs"),
            "{msg}"
        );
        assert!(
            msg.contains("minimal input: 500") && msg.contains("seed: 0x"),
            "{msg}"
        );
    }

    /// Run by the test below in a child process: its third case never returns.
    #[test]
    #[ignore = "hangs on purpose; run by a_hung_case_aborts_naming_its_input"]
    fn self_test_hang() {
        check("self_test_hang", 10, 0u32..1, |_| {
            static N: AtomicU64 = AtomicU64::new(0);
            if N.fetch_add(1, Ordering::Relaxed) == 2 {
                std::thread::sleep(Duration::from_secs(3600));
            }
            Ok(true)
        });
    }

    #[test]
    fn a_hung_case_aborts_naming_its_input() {
        // Through sh for `ulimit -c 0`: the abort must leave no core file behind.
        let out = std::process::Command::new("sh")
            .args(["-c", "ulimit -c 0; exec \"$0\" \"$@\""])
            .arg(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "tests::self_test_hang",
                "--ignored",
                "--nocapture",
            ])
            .env("HANDCLAY_FUZZ_HANG_S", "1")
            .env_remove("HANDCLAY_FUZZ_CASES")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{err}");
        assert!(
            err.contains("fuzz-result self_test_hang FAILED 3 "),
            "{err}"
        );
        assert!(
            err.contains("HUNG: a case ran over 1 s") && err.contains("input: 0"),
            "{err}"
        );
    }

    #[test]
    fn runs_are_reproducible_and_count_cases() {
        let seen = |name: &str| {
            let v = Mutex::new(Vec::new());
            let r = check(name, 50, any::<u64>(), |x| {
                v.lock().unwrap().push(x);
                Ok(x % 2 == 0)
            });
            assert_eq!(r.cases, 50);
            assert!(r.accepted > 0 && r.accepted < 50);
            v.into_inner().unwrap()
        };
        assert_eq!(seen("self_test_a"), seen("self_test_a"));
        assert_ne!(seen("self_test_a"), seen("self_test_b"));
    }
}
