//! Vector sequences refilled in place, for the per-tick paths of both sides: the controller's
//! outcome (agent) and the vessel's accepted input sequence (plant).

use nalgebra::DVector;

/// Makes `target` hold `sources`, one vector each, reusing `target`'s vectors where their
/// lengths match (a vector of another length is replaced, the surplus dropped).
pub fn refill<'a>(
    target: &mut Vec<DVector<f64>>,
    sources: impl ExactSizeIterator<Item = &'a [f64]>,
) {
    target.truncate(sources.len());
    for (index, source) in sources.enumerate() {
        match target.get_mut(index) {
            Some(kept) if kept.len() == source.len() => kept.copy_from_slice(source),
            Some(kept) => *kept = DVector::from_column_slice(source),
            None => target.push(DVector::from_column_slice(source)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vectors(rows: &[&[f64]]) -> Vec<DVector<f64>> {
        rows.iter().map(|r| DVector::from_column_slice(r)).collect()
    }

    fn refilled(mut target: Vec<DVector<f64>>, source: &[DVector<f64>]) -> Vec<DVector<f64>> {
        refill(&mut target, source.iter().map(|v| v.as_slice()));
        target
    }

    #[test]
    fn refill_gives_the_source_whatever_the_target_held() {
        let source = vectors(&[&[1.0, 2.0], &[3.0, 4.0], &[5.0, 6.0]]);
        let targets = [
            Vec::new(),
            vectors(&[&[9.0, 9.0]]),
            vectors(&[&[9.0], &[9.0, 9.0, 9.0], &[9.0, 9.0], &[9.0, 9.0]]),
        ];
        for target in targets {
            assert_eq!(refilled(target, &source), source);
        }
    }

    #[test]
    fn refill_keeps_the_targets_storage_where_the_lengths_match() {
        let target = vectors(&[&[9.0, 9.0], &[9.0, 9.0]]);
        let storage = target[1].as_ptr();
        let copied = refilled(target, &vectors(&[&[1.0, 2.0], &[3.0, 4.0]]));
        assert_eq!(copied[1].as_ptr(), storage);
        assert_eq!(copied[1].as_slice(), &[3.0, 4.0]);
    }
}
