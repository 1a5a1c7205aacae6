//! A results CSV file, written with the `csv` crate: a header line, then one serialized row
//! each (a tuple or a struct of numbers, booleans, strings and options), numbers in their
//! shortest round-trip form (`4.11e-23`, never 23 zeros; docs/RESULTS.md). The coordinator's
//! files and every kind's go through it.

use std::path::Path;

use crate::registry::KindError;

/// Writes `path`: `header`, then `rows` in order (each with the header's fields).
pub fn write_csv<R: serde::Serialize>(
    path: &Path,
    header: &[&str],
    rows: impl IntoIterator<Item = R>,
) -> Result<(), KindError> {
    write_csv_io(path, header, rows).map_err(|e| KindError::io(path, e))
}

/// [`write_csv`] with the I/O error itself (a full disk stays `StorageFull`).
pub fn write_csv_io<R: serde::Serialize>(
    path: &Path,
    header: &[&str],
    rows: impl IntoIterator<Item = R>,
) -> std::io::Result<()> {
    let mut writer = csv::WriterBuilder::new()
        .has_headers(false)
        .from_path(path)
        .map_err(csv_io_error)?;
    writer.write_record(header).map_err(csv_io_error)?;
    for row in rows {
        writer.serialize(row).map_err(csv_io_error)?;
    }
    writer.flush()
}

/// The I/O error behind a `csv` error, its kind kept (`csv`'s own conversion makes every error
/// `Other`, and a full disk would no longer read as one); a row that does not fit the file
/// (a record of the wrong length, a value `csv` cannot write) is `InvalidData`.
pub fn csv_io_error(error: csv::Error) -> std::io::Error {
    match error.into_kind() {
        csv::ErrorKind::Io(error) => error,
        other => std::io::Error::new(std::io::ErrorKind::InvalidData, format!("{other:?}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_follow_the_header_with_short_numbers() {
        let path = std::env::temp_dir().join(format!("kind-csv-{}.csv", std::process::id()));
        let rows = [
            (0u64, 0.0, 4.11e-23, None),
            (1, 0.1 + 0.2, 1.0, Some("held")),
        ];
        write_csv(&path, &["tick", "time_s", "value", "note"], rows).expect("written");
        let text = std::fs::read_to_string(&path).expect("read");
        std::fs::remove_file(&path).expect("removed");
        assert_eq!(
            text,
            "tick,time_s,value,note\n0,0.0,4.11e-23,\n1,0.30000000000000004,1.0,held\n"
        );
    }

    /// A full disk stays a full disk through the `csv` crate (its own conversion says `Other`).
    #[test]
    fn a_full_disk_is_reported_as_one() {
        let rows = (0..10_000).map(|i| (i, 0.5));
        let error = write_csv_io(Path::new("/dev/full"), &["a", "b"], rows).expect_err("full");
        assert_eq!(error.kind(), std::io::ErrorKind::StorageFull, "{error}");
    }

    #[test]
    fn a_file_that_cannot_be_written_names_its_path() {
        let path = Path::new("/nonexistent-dir/x.csv");
        let error = write_csv(path, &["a"], [(1,)]).expect_err("no such folder");
        assert!(
            error.to_string().contains("/nonexistent-dir/x.csv"),
            "{error}"
        );
    }
}
