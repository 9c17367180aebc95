//! The patches ranked by unshot power, for choosing each shot without scanning every patch.
//!
//! A tournament tree (a complete binary tree over the patches, each node holding the brighter
//! of its two children and the sum of their powers): changing one patch's power re-plays the
//! O(log P) matches above it, the brightest patch sits at the root, and so does the total. A
//! shot changes its own patch and those its receivers belong to, so choosing the next costs
//! O(receivers reached · log P) instead of the O(P) of a scan, which on a level of 50,000
//! patches shooting 160-cell weak shots is most of each shot's time.
//!
//! Brighter means more power, ties to the lower index: a total order, so the winner is the same
//! whichever way it is found. The total is summed pairwise in the tree's fixed shape, so it is
//! the same on every run too.

/// One match's result: the winner's power and index, and the sum of the powers below.
#[derive(Clone, Copy, Debug)]
struct Node {
    power: f64,
    index: u32,
    total: f64,
}

const EMPTY: Node = Node {
    power: f64::NEG_INFINITY,
    index: u32::MAX,
    total: 0.0,
};

fn play(a: Node, b: Node) -> Node {
    let winner = if b.power > a.power || (b.power == a.power && b.index < a.index) {
        b
    } else {
        a
    };
    Node {
        total: a.total + b.total,
        ..winner
    }
}

/// Patches by power (any non-negative measure; the solver's is unshot power, channels summed).
#[derive(Clone, Debug)]
pub(super) struct PowerQueue {
    /// Leaves at `leaves..2 * leaves`, node k's children at 2k and 2k + 1, the root at 1.
    nodes: Vec<Node>,
    leaves: usize,
}

impl PowerQueue {
    /// A queue over `powers`, patch i at `powers[i]`.
    pub fn new(powers: impl ExactSizeIterator<Item = f64>) -> Self {
        let leaves = powers.len().next_power_of_two().max(1);
        let mut nodes = vec![EMPTY; 2 * leaves];
        for (i, power) in powers.enumerate() {
            nodes[leaves + i] = Node {
                power,
                index: i as u32,
                total: power,
            };
        }
        for k in (1..leaves).rev() {
            nodes[k] = play(nodes[2 * k], nodes[2 * k + 1]);
        }
        Self { nodes, leaves }
    }

    /// Patch `index` now holds `power`.
    pub fn set(&mut self, index: usize, power: f64) {
        let node = Node {
            power,
            index: index as u32,
            total: power,
        };
        self.set_leaf(index, node);
    }

    /// The sum of every patch's power.
    pub fn total(&self) -> f64 {
        self.nodes[1].total
    }

    /// The `count` brightest patches (all of them if fewer), brightest first, with their powers.
    pub fn brightest(&mut self, count: usize) -> Vec<(f64, usize)> {
        let mut best = Vec::with_capacity(count.min(self.leaves));
        while best.len() < count {
            let root = self.nodes[1];
            if root.index == u32::MAX {
                break;
            }
            best.push((root.power, root.index as usize));
            // Out of the running until all are found, then back.
            self.set_leaf(root.index as usize, EMPTY);
        }
        for &(power, index) in &best {
            self.set(index, power);
        }
        best
    }

    fn set_leaf(&mut self, index: usize, node: Node) {
        let mut k = self.leaves + index;
        self.nodes[k] = node;
        while k > 1 {
            k /= 2;
            self.nodes[k] = play(self.nodes[2 * k], self.nodes[2 * k + 1]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_brightest_come_first_with_ties_to_the_lower_index_and_stay_queued() {
        let mut queue = PowerQueue::new([1.0, 3.0, 2.0, 3.0, 0.0].into_iter());
        assert_eq!(queue.brightest(3), vec![(3.0, 1), (3.0, 3), (2.0, 2)]);
        assert_eq!(queue.brightest(1), vec![(3.0, 1)]);
        assert_eq!(queue.brightest(9).len(), 5);
        assert_eq!(queue.total(), 9.0);
    }

    #[test]
    fn a_set_power_moves_the_patch_and_the_total() {
        let mut queue = PowerQueue::new([1.0, 3.0, 2.0].into_iter());
        queue.set(1, 0.5);
        assert_eq!(queue.brightest(2), vec![(2.0, 2), (1.0, 0)]);
        queue.set(0, 4.0);
        assert_eq!(queue.brightest(1), vec![(4.0, 0)]);
        assert_eq!(queue.total(), 6.5);
    }

    #[test]
    fn the_queue_agrees_with_a_scan_after_many_changes() {
        let n = 1000;
        let mut powers: Vec<f64> = (0..n).map(|i| ((i * 7919) % 101) as f64).collect();
        let mut queue = PowerQueue::new(powers.iter().copied());
        for step in 0..5000usize {
            let i = (step * 104_729) % n;
            powers[i] = ((step * 31) % 97) as f64;
            queue.set(i, powers[i]);
            let scan = (0..n)
                .map(|i| (powers[i], i))
                .reduce(|a, b| if b.0 > a.0 { b } else { a })
                .unwrap();
            assert_eq!(queue.brightest(1), vec![scan]);
        }
        assert_eq!(queue.total(), powers.iter().sum::<f64>());
    }

    #[test]
    fn an_empty_queue_has_no_brightest() {
        let mut queue = PowerQueue::new(std::iter::empty());
        assert!(queue.brightest(2).is_empty());
        assert_eq!(queue.total(), 0.0);
    }
}
