//! The machine measurements of the benchmarks, one JSON line each:
//!
//!   probe triad ELEMENTS REPEATS THREADS   → {"bytes_per_second": …}
//!   probe cores ITERATIONS REPEATS THREADS → {"clock_hz": …, "adds_per_cycle": …} (null off x86-64)
//!
//! Every number is an integer ≥ 1; THREADS is the size of the rayon pool they run on.
use std::process::ExitCode;

fn count(args: &[String], i: usize, name: &str) -> Result<u64, String> {
    let raw = args.get(i).ok_or(format!("missing {name}"))?;
    match raw.parse::<u64>() {
        Ok(v) if v >= 1 => Ok(v),
        _ => Err(format!("invalid {name} = {raw:?}: an integer >= 1")),
    }
}

fn run(args: &[String]) -> Result<String, String> {
    let usage = "usage: probe triad|cores SIZE REPEATS THREADS";
    let what = args.first().ok_or(usage)?.as_str();
    let size_name = match what {
        "triad" => "ELEMENTS",
        "cores" => "ITERATIONS",
        _ => return Err(format!("invalid probe {what:?}: triad or cores\n{usage}")),
    };
    let size = count(args, 1, size_name)?;
    let repeats = count(args, 2, "REPEATS")? as usize;
    let threads = count(args, 3, "THREADS")? as usize;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| format!("cannot start {threads} threads: {e}"))?;
    Ok(pool.install(|| match what {
        "triad" => format!(
            "{{\"bytes_per_second\": {}}}",
            mpcflow_lab::triad_bandwidth(size as usize, repeats)
        ),
        _ => match mpcflow_lab::core_throughput(size, repeats) {
            Some(c) => format!(
                "{{\"clock_hz\": {}, \"adds_per_cycle\": {}}}",
                c.clock_hz, c.adds_per_cycle
            ),
            None => "{\"clock_hz\": null, \"adds_per_cycle\": null}".to_string(),
        },
    }))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(line) => {
            println!("{line}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("probe: {e}");
            ExitCode::from(2)
        }
    }
}
