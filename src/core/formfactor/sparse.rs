//! Form factors to the receivers a shot reached, and nothing for the rest.
//!
//! A shot of c dome cells (hemicube pixels, rays) reaches at most c receivers, however many the
//! scene holds. Keeping its result as a dense vector over every receiver id made each shot cost
//! O(all receivers) in allocation, zeroing and summing: on a level of millions of elements that,
//! not the dome, was the shot's cost. A shot instead lists its hits, (receiver id, ΔF) in the
//! order it found them, and [`SparseFormFactors`] sums them per id.
//!
//! Determinism: the hits of one id are added in the order they were listed (a stable sort by id,
//! then a sum per run), which is the order a dense vector filled hit by hit adds them in, so the
//! sums are bit for bit those of the dense vector, whatever the thread count.

/// One hit of a shot: the receiver id and the form factor it adds.
pub type Hit = (u32, f64);

/// Form factors sorted by receiver id, each id once; ids absent have F = 0.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SparseFormFactors {
    entries: Vec<Hit>,
}

impl SparseFormFactors {
    /// Sums `hits` per id, each id's hits added in the order given.
    pub fn from_hits(mut hits: Vec<Hit>) -> Self {
        // Stable: equal ids keep their order, so each sum runs in hit order.
        hits.sort_by_key(|hit| hit.0);
        let mut entries: Vec<Hit> = Vec::with_capacity(hits.len());
        for (id, f) in hits {
            match entries.last_mut() {
                Some(last) if last.0 == id => last.1 += f,
                // 0 + f = f exactly: a run's sum starts as a dense vector's slot does.
                _ => entries.push((id, f)),
            }
        }
        Self { entries }
    }

    /// The weighted sum Σ_k w_k F_k of several shots' form factors, each id's terms added in the
    /// order of `parts` (as dense vectors summed one after another add them).
    pub fn weighted_sum(parts: &[(f64, SparseFormFactors)]) -> Self {
        let hits: Vec<Hit> = parts
            .iter()
            .flat_map(|(weight, part)| part.entries.iter().map(move |&(id, f)| (id, weight * f)))
            .collect();
        Self::from_hits(hits)
    }

    /// (id, F) in increasing id order.
    pub fn iter(&self) -> impl Iterator<Item = Hit> + '_ {
        self.entries.iter().copied()
    }

    /// F for receiver `id` (0 where the shot did not reach it).
    pub fn get(&self, id: u32) -> f64 {
        self.position(id).map_or(0.0, |k| self.entries[k].1)
    }

    /// Sets F for `id`, inserting it in order where absent.
    pub fn set(&mut self, id: u32, value: f64) {
        match self.entries.binary_search_by_key(&id, |hit| hit.0) {
            Ok(k) => self.entries[k].1 = value,
            Err(k) => self.entries.insert(k, (id, value)),
        }
    }

    /// Multiplies every form factor by `scale`.
    pub fn scale(&mut self, scale: f64) {
        self.entries.iter_mut().for_each(|hit| hit.1 *= scale);
    }

    /// Σ_j F_j, in id order.
    pub fn sum(&self) -> f64 {
        self.entries.iter().map(|hit| hit.1).sum()
    }

    /// How many receivers were reached.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The dense vector over `id_count` ids.
    pub fn to_dense(&self, id_count: usize) -> Vec<f64> {
        let mut dense = vec![0.0; id_count];
        for (id, f) in self.iter() {
            dense[id as usize] = f;
        }
        dense
    }

    /// The nonzero entries of a dense vector.
    pub fn from_dense(dense: &[f64]) -> Self {
        let entries = dense
            .iter()
            .enumerate()
            .filter(|(_, f)| **f != 0.0)
            .map(|(id, f)| (id as u32, *f))
            .collect();
        Self { entries }
    }

    fn position(&self, id: u32) -> Option<usize> {
        self.entries.binary_search_by_key(&id, |hit| hit.0).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_sum_per_id_as_a_dense_vector_filled_in_their_order_does() {
        // Values whose sum depends on the order of addition.
        let hits = vec![(3, 0.1), (1, 1e16), (3, 0.2), (1, 1.0), (3, 0.3), (1, 1.0)];
        let mut dense = [0.0f64; 5];
        for &(id, f) in &hits {
            dense[id as usize] += f;
        }
        let sparse = SparseFormFactors::from_hits(hits);
        assert_eq!(sparse.len(), 2);
        for (id, value) in dense.iter().enumerate() {
            assert_eq!(sparse.get(id as u32).to_bits(), value.to_bits(), "id {id}");
        }
        assert_eq!(sparse.to_dense(5), dense.to_vec());
        assert_eq!(SparseFormFactors::from_dense(&dense), sparse);
    }

    #[test]
    fn a_weighted_sum_adds_parts_in_their_order() {
        let a = SparseFormFactors::from_hits(vec![(0, 0.5), (2, 0.25)]);
        let b = SparseFormFactors::from_hits(vec![(2, 0.5), (4, 1.0)]);
        let sum = SparseFormFactors::weighted_sum(&[(0.5, a), (0.25, b)]);
        let expected = [(0, 0.25), (2, 0.5 * 0.25 + 0.25 * 0.5), (4, 0.25)];
        assert_eq!(sum.iter().collect::<Vec<_>>(), expected);
        assert_eq!(sum.sum(), 0.75);
    }

    #[test]
    fn set_inserts_in_order_and_scale_keeps_ids() {
        let mut f = SparseFormFactors::from_hits(vec![(5, 1.0), (1, 2.0)]);
        f.set(3, 4.0);
        f.set(5, 0.5);
        f.scale(2.0);
        assert_eq!(f.iter().collect::<Vec<_>>(), [(1, 4.0), (3, 8.0), (5, 1.0)]);
        assert_eq!(f.get(2), 0.0);
        assert!(SparseFormFactors::default().is_empty());
    }
}
