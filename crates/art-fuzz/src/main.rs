//! `art-fuzz`: fuzz one reader (or all) for a time or case budget, print
//! what was found, and exit non-zero on any failure.
//!
//! cargo run --release -p art-fuzz -- [--reader NAME|all] [--seconds S]
//!     [--cases N] [--seed N] [--failures DIR]

use art_fuzz::{run, Budget, Reader};
use std::time::Duration;

fn main() -> std::process::ExitCode {
    let mut args = std::env::args().skip(1);
    let (mut readers, mut seconds, mut cases, mut seed) =
        (Reader::ALL.to_vec(), 60.0, usize::MAX, 0);
    let mut failures = std::path::PathBuf::from("fuzz-failures");
    while let Some(flag) = args.next() {
        let value = args.next().unwrap_or_default();
        let parsed = match flag.as_str() {
            "--reader" if value == "all" => Ok(()),
            "--reader" => Reader::from_name(&value)
                .map(|r| readers = vec![r])
                .ok_or(format!("--reader: one of transforms, parts-json, obj, urdf, safetensors, all; got `{value}`")),
            "--seconds" => value.parse().map(|v| seconds = v).map_err(|e| format!("--seconds: {e}")),
            "--cases" => value.parse().map(|v| cases = v).map_err(|e| format!("--cases: {e}")),
            "--seed" => value.parse().map(|v| seed = v).map_err(|e| format!("--seed: {e}")),
            "--failures" => {
                failures = value.into();
                Ok(())
            }
            other => Err(format!("unknown flag `{other}` (see the top of crates/art-fuzz/src/main.rs)")),
        };
        if let Err(e) = parsed {
            eprintln!("art-fuzz: {e}");
            return std::process::ExitCode::FAILURE;
        }
    }
    let budget = Budget { cases, time: Duration::from_secs_f64(seconds) };
    let mut clean = true;
    for reader in readers {
        match run(reader, seed, budget, &failures) {
            Ok(r) => {
                println!(
                    "{}: {} cases in {seconds:.0} s budget, {} accepted, {} refused, {} failures",
                    reader.name(),
                    r.cases,
                    r.accepted,
                    r.refused,
                    r.failures.len()
                );
                for (what, path) in r.failures.iter().take(20) {
                    println!("  {what} ({})", path.display());
                }
                clean &= r.failures.is_empty();
            }
            Err(e) => {
                eprintln!("{}: {e}", reader.name());
                clean = false;
            }
        }
    }
    if clean {
        std::process::ExitCode::SUCCESS
    } else {
        std::process::ExitCode::FAILURE
    }
}
