//! The item buffer shared by the dome and the hemicube: per cell (or pixel), the nearest receiver
//! along the cell's direction and its distance, then the sum of delta form factors per receiver.
//!
//! Parallel and deterministic: receivers are rasterized in fixed-size chunks, the chunks a worker
//! takes into that worker's buffer, and buffers merge by keeping, per cell, the smaller (depth,
//! receiver index) pair. That is a total order, so the merge is associative and commutative and
//! the final buffer — hence every hit, listed afterwards in cell order — does not depend on how
//! rayon splits work.

use rayon::prelude::*;

use super::{Hit, Receiver, ReceiverSet, Shooter, ShotLoss};

const NONE: u32 = u32::MAX;
/// Receivers per parallel task; below two chunks everything runs on the calling thread.
const CHUNK: usize = 512;

pub(crate) struct ItemBuffer {
    depth: Vec<f64>,
    item: Vec<u32>,
}

impl ItemBuffer {
    fn new(cells: usize) -> Self {
        Self {
            depth: vec![f64::INFINITY; cells],
            item: vec![NONE; cells],
        }
    }

    /// Offers receiver `index` at `depth` to `cell`.
    #[inline]
    pub(crate) fn offer(&mut self, cell: usize, depth: f64, index: u32) {
        let (d, i) = (self.depth[cell], self.item[cell]);
        if depth < d || (depth == d && index < i) {
            self.depth[cell] = depth;
            self.item[cell] = index;
        }
    }

    fn merge(mut self, other: Self) -> Self {
        for cell in 0..self.depth.len() {
            self.offer(cell, other.depth[cell], other.item[cell]);
        }
        self
    }
}

/// Rasterizes every receiver with `raster(receiver, index, buffer)` into a buffer of `cells`
/// cells, then lists (receiver id, `deltas[cell]`) for the receiver each cell sees.
pub(crate) fn shoot_with_item_buffer<R>(
    cells: usize,
    deltas: &[f64],
    shooter: &Shooter,
    receivers: &ReceiverSet,
    hits: &mut Vec<Hit>,
    raster: R,
) -> ShotLoss
where
    R: Fn(&Receiver, u32, &mut ItemBuffer) + Sync,
{
    let list = receivers.receivers();
    let render_chunk = |first: usize, chunk: &[Receiver], buffer: &mut ItemBuffer| {
        for (k, receiver) in chunk.iter().enumerate() {
            if Some(receiver.surface) != shooter.surface {
                raster(receiver, (first + k) as u32, buffer);
            }
        }
    };
    let buffer = if list.len() <= CHUNK {
        let mut buffer = ItemBuffer::new(cells);
        render_chunk(0, list, &mut buffer);
        buffer
    } else {
        // One buffer per worker, not per chunk: a buffer is as large as the dome.
        list.par_chunks(CHUNK)
            .enumerate()
            .fold(
                || ItemBuffer::new(cells),
                |mut buffer, (c, chunk)| {
                    render_chunk(c * CHUNK, chunk, &mut buffer);
                    buffer
                },
            )
            .reduce_with(ItemBuffer::merge)
            .unwrap_or_else(|| ItemBuffer::new(cells))
    };

    accumulate(&buffer.item, deltas, shooter, list, hits)
}

/// Cells per parallel task when tracing.
const TRACE_CHUNK: usize = 256;

/// The same item buffer filled the other way round: one ray per cell along `direction(cell)`
/// (world space) through the receivers' BVH, which returns the nearest receiver at the exact f64
/// ray–plane distance — what projecting every receiver and keeping the nearest per cell gives,
/// at O(cells · log receivers) instead of O(receivers + covered cells) per shot. Cells whose
/// delta is zero (below the horizon) are not traced. Each cell is independent and the sum runs in
/// cell order, so the result does not depend on the thread count.
pub(crate) fn shoot_with_rays<D>(
    deltas: &[f64],
    shooter: &Shooter,
    receivers: &ReceiverSet,
    hits: &mut Vec<Hit>,
    direction: D,
) -> ShotLoss
where
    D: Fn(usize) -> glam::DVec3 + Sync,
{
    let trace = |cell: usize| -> u32 {
        if deltas[cell] <= 0.0 {
            return NONE;
        }
        receivers
            .nearest_hit(shooter.origin, direction(cell), shooter.surface)
            .map_or(NONE, |(index, _)| index as u32)
    };
    let items: Vec<u32> = if deltas.len() <= TRACE_CHUNK {
        (0..deltas.len()).map(trace).collect()
    } else {
        (0..deltas.len())
            .into_par_iter()
            .with_min_len(TRACE_CHUNK)
            .map(trace)
            .collect()
    };
    accumulate(&items, deltas, shooter, receivers.receivers(), hits)
}

/// Lists each cell's delta as a hit on the receiver it sees, in cell order; what sees nothing
/// escaped, what sees a back face is lost there.
fn accumulate(
    items: &[u32],
    deltas: &[f64],
    shooter: &Shooter,
    list: &[Receiver],
    hits: &mut Vec<Hit>,
) -> ShotLoss {
    let mut loss = ShotLoss::default();
    for (cell, &index) in items.iter().enumerate() {
        let delta = deltas[cell];
        if delta == 0.0 {
            continue;
        }
        if index == NONE {
            loss.escaped += delta;
            continue;
        }
        let receiver = &list[index as usize];
        if receiver.height_of(shooter.origin) > 0.0 {
            hits.push((receiver.id, delta));
        } else {
            loss.back_face += delta;
        }
    }
    loss
}
