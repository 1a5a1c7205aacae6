//! The coordinator's stdout protocol, read by `fleet run`: one line per event.

/// The services exist and the setups are published: the other processes may start.
pub const READY: &str = "READY";
/// `PROGRESS <tick> <total>`
pub const PROGRESS: &str = "PROGRESS";
/// `DONE <completed:true|false>`
pub const DONE: &str = "DONE";

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Line {
    Ready,
    Progress { tick: u64, total: u64 },
    Done { completed: bool },
}

pub fn progress_line(tick: u64, total: u64) -> String {
    format!("{PROGRESS} {tick} {total}")
}

pub fn parse(line: &str) -> Option<Line> {
    let mut words = line.split_whitespace();
    match words.next()? {
        READY => Some(Line::Ready),
        PROGRESS => Some(Line::Progress {
            tick: words.next()?.parse().ok()?,
            total: words.next()?.parse().ok()?,
        }),
        DONE => Some(Line::Done {
            completed: words.next()? == "true",
        }),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_round_trip() {
        assert_eq!(parse(READY), Some(Line::Ready));
        assert_eq!(
            parse(&progress_line(3, 80)),
            Some(Line::Progress { tick: 3, total: 80 })
        );
        assert_eq!(parse("DONE false"), Some(Line::Done { completed: false }));
        assert_eq!(parse("noise"), None);
    }
}
