//! `fleet plot RUN... [--format png|svg] [--only NAME] [--out DIR]`: a finished run's generic
//! figures (states, inputs) redrawn from its results folder alone (`figures::run_figures`).
//! One run is drawn into `RUN/figures/`; several are overlaid into `--out`, which they need
//! (no default folder for them: an overlay drawn into one of the runs would mix with its
//! own figures, one drawn into the current folder would land wherever `fleet` happened to run).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use figures::run_figures::{self, Format, RunFigureError};

/// What `fleet plot` was asked for.
#[derive(Debug, Clone)]
pub struct PlotOptions {
    pub runs: Vec<PathBuf>,
    pub format: Format,
    pub only: Option<String>,
    pub out: Option<PathBuf>,
}

/// Why `fleet plot` drew nothing.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("{0} runs are overlaid into one folder: name it with --out DIR")]
    OutRequired(usize),
    #[error(transparent)]
    Figures(#[from] RunFigureError),
}

/// Draws the figures and prints the files written, one a line.
pub fn plot(options: &PlotOptions) -> Result<ExitCode, PlotError> {
    let out = out_dir(options)?;
    let runs: Vec<&Path> = options.runs.iter().map(PathBuf::as_path).collect();
    let written = run_figures::draw_runs(&runs, &out, options.format, options.only.as_deref())?;
    for path in written {
        outln!("{}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// `--out`, or one run's own `figures/` folder.
fn out_dir(options: &PlotOptions) -> Result<PathBuf, PlotError> {
    match (&options.out, options.runs.as_slice()) {
        (Some(out), _) => Ok(out.clone()),
        (None, [run]) => Ok(run.join("figures")),
        (None, runs) => Err(PlotError::OutRequired(runs.len())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options(runs: &[&str], out: Option<&str>) -> PlotOptions {
        PlotOptions {
            runs: runs.iter().map(PathBuf::from).collect(),
            format: Format::Svg,
            only: None,
            out: out.map(PathBuf::from),
        }
    }

    #[test]
    fn one_run_draws_into_its_figures_folder_several_need_out() {
        let one = out_dir(&options(&["runs/a"], None)).expect("a default");
        assert_eq!(one, Path::new("runs/a/figures"));
        let given = out_dir(&options(&["runs/a", "runs/b"], Some("cmp"))).expect("given");
        assert_eq!(given, Path::new("cmp"));
        let missing = out_dir(&options(&["runs/a", "runs/b"], None)).expect_err("no --out");
        assert!(missing.to_string().contains("--out"), "{missing}");
    }
}
