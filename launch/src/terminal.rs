//! Lines for the terminal that never panic. `println!` panics when stdout is a closed pipe
//! (`fleet ps | head -1`) or a full device; here a line that cannot be written is dropped, so
//! the command ends as it would have (and a run goes on: its results are files, not output).

use std::fmt::Arguments;
use std::io::Write;

/// Writes one line to stdout; an error drops it.
pub fn out(args: Arguments<'_>) {
    let mut stdout = std::io::stdout().lock();
    let _ = stdout
        .write_fmt(args)
        .and_then(|()| stdout.write_all(b"\n"));
}

/// Writes one line to stderr; an error drops it.
pub fn err(args: Arguments<'_>) {
    let mut stderr = std::io::stderr().lock();
    let _ = stderr
        .write_fmt(args)
        .and_then(|()| stderr.write_all(b"\n"));
}

/// `println!` that drops a line it cannot write.
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::terminal::out(format_args!($($arg)*))
    };
}

/// `eprintln!` that drops a line it cannot write.
macro_rules! errln {
    ($($arg:tt)*) => {
        $crate::terminal::err(format_args!($($arg)*))
    };
}
