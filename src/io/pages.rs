//! Atlas pages: the lightmaps of many mesh instances packed into a few shared textures, each
//! instance shown through its rectangle (Bevy's `Lightmap::uv_rect`).
//!
//! Why: a level of 100 meshes would otherwise ship 100+ textures, and Bevy cannot draw meshes
//! with different lightmap textures in one draw call unless bindless textures are in use (its
//! `bevy_pbr::lightmap` docs say to atlas them). The packing places the instances' maps whole
//! (skyline bottom-left, tallest first), so the pages hold exactly the light the per-instance
//! maps hold.
//!
//! Data flow: the baked per-instance [`Lightmap`]s → [`PageLayout::pack`] (their sizes and the
//! largest side a texture may have) → [`PageLayout::compose`] per page (and per light layer,
//! with the same layout) → the files and the manifest's `uv_rect` and `offset` per entry.
//!
//! Gutters: a map sharing a page gets a ring of [`GUTTER`] texels copied from its own edge
//! texels, so a sampler reading across its edge — bilinear reads half a texel beyond, Bevy's
//! bicubic 4-tap into the second texel — sees what clamp-to-edge showed on a map of its own, and
//! never a neighbour's light. A map too big to share a page with its gutter keeps a page of its
//! own, without one.
//!
//! Precision: Bevy packs `uv_rect` into 16-bit unorms, so a rectangle's corners move by up to
//! 1/131,070 of the page (0.03 texels on a 4,096-texel page): far inside the gutter.

use glam::DVec3;

use crate::bake::lightmap::Lightmap;

/// Texels copied around each map that shares a page.
pub const GUTTER: u32 = 2;

/// Where a map lies: its page and the texel of the page its own texel (0, 0) is at.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Placement {
    pub page: usize,
    pub offset: [u32; 2],
}

/// The pages of a bake and where each map lies on them.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PageLayout {
    /// Width and height of each page, texels.
    pub pages: Vec<[u32; 2]>,
    /// Per map, in the order given.
    pub placements: Vec<Placement>,
    /// Per map, its width and height (as given).
    pub sizes: Vec<[u32; 2]>,
}

/// A page being filled: its skyline, the top edge of what is placed, as (x, y, width) segments
/// from left to right covering the page's width.
struct Skyline {
    segments: Vec<[u32; 3]>,
    width: u32,
    height: u32,
}

impl Skyline {
    fn new(width: u32, height: u32) -> Self {
        Self {
            segments: vec![[0, 0, width]],
            width,
            height,
        }
    }

    /// The lowest place a `w` × `h` rectangle rests on the skyline (then the leftmost), if any.
    fn find(&self, w: u32, h: u32) -> Option<[u32; 2]> {
        let mut best: Option<[u32; 2]> = None;
        for (i, &[x, _, _]) in self.segments.iter().enumerate() {
            if self.width - x < w {
                break;
            }
            // It rests on the highest segment under its width.
            let mut y = 0;
            let mut covered = 0;
            for &[_, sy, sw] in &self.segments[i..] {
                y = y.max(sy);
                covered += sw;
                if covered >= w {
                    break;
                }
            }
            if self.height - y < h {
                continue;
            }
            if best.is_none_or(|[_, by]| y < by) {
                best = Some([x, y]);
            }
        }
        best
    }

    /// Raises the skyline over a rectangle placed at `at`.
    fn place(&mut self, at: [u32; 2], w: u32, h: u32) {
        let [x, y] = at;
        let (start, end) = (x, x + w);
        let mut segments = Vec::with_capacity(self.segments.len() + 2);
        for &[sx, sy, sw] in &self.segments {
            let s_end = sx + sw;
            if s_end <= start || sx >= end {
                segments.push([sx, sy, sw]);
                continue;
            }
            if sx < start {
                segments.push([sx, sy, start - sx]);
            }
            if sx <= start {
                segments.push([start, y + h, w]);
            }
            if s_end > end {
                segments.push([end, sy, s_end - end]);
            }
        }
        // Neighbours of one height are one segment.
        let mut merged: Vec<[u32; 3]> = Vec::with_capacity(segments.len());
        for s in segments {
            match merged.last_mut() {
                Some(last) if last[1] == s[1] => last[2] += s[2],
                _ => merged.push(s),
            }
        }
        self.segments = merged;
    }

    /// The width and height of what lies on the page.
    fn used(&self) -> [u32; 2] {
        let top = self.segments.iter().map(|s| s[1]).max().unwrap_or(0);
        let right = self
            .segments
            .iter()
            .filter(|s| s[1] > 0)
            .map(|s| s[0] + s[2])
            .max()
            .unwrap_or(0);
        [right, top]
    }
}

/// Maps placed on pages of one width: per map, its page and corner; the pages' used sizes.
struct Filled {
    at: Vec<(usize, [u32; 2])>,
    pages: Vec<[u32; 2]>,
}

/// Padded sizes (in the order given: tallest first) placed onto pages `width` wide and at most
/// `max_side` high, each where it rests lowest on the first page it fits.
fn fill(padded: &[(usize, [u32; 2])], width: u32, max_side: u32) -> Filled {
    let mut pages: Vec<Skyline> = Vec::new();
    let mut at = Vec::with_capacity(padded.len());
    for &(_, [w, h]) in padded {
        let found = pages
            .iter()
            .enumerate()
            .find_map(|(p, page)| Some((p, page.find(w, h)?)));
        let (p, corner) = found.unwrap_or_else(|| {
            pages.push(Skyline::new(width, max_side));
            (pages.len() - 1, [0, 0])
        });
        pages[p].place(corner, w, h);
        at.push((p, corner));
    }
    Filled {
        at,
        pages: pages.iter().map(Skyline::used).collect(),
    }
}

impl PageLayout {
    /// One page per map, each at its origin: the layout of per-instance lightmaps.
    pub fn one_per_map(sizes: &[[u32; 2]]) -> Self {
        Self {
            pages: sizes.to_vec(),
            placements: (0..sizes.len())
                .map(|page| Placement {
                    page,
                    offset: [0, 0],
                })
                .collect(),
            sizes: sizes.to_vec(),
        }
    }

    /// Packs maps of `sizes` (width, height) onto pages no side of which exceeds `max_side`,
    /// each shared map inside its gutter: skyline bottom-left placement, tallest first, of
    /// the page width (from the narrowest that holds the widest map, up to `max_side`) whose
    /// pages cover the least area. Deterministic: the layout depends only on the sizes, in
    /// their order. Pages are cropped to what they hold.
    pub fn pack(sizes: &[[u32; 2]], max_side: u32) -> Self {
        let mut placements = vec![
            Placement {
                page: 0,
                offset: [0, 0]
            };
            sizes.len()
        ];
        // Maps that cannot share with their gutter get pages of their own after the shared ones.
        let (mut shared, mut alone) = (Vec::new(), Vec::new());
        for (i, &[w, h]) in sizes.iter().enumerate() {
            let padded = [w + 2 * GUTTER, h + 2 * GUTTER];
            if padded[0] > max_side || padded[1] > max_side {
                alone.push(i);
            } else {
                shared.push((i, padded));
            }
        }
        // Tallest first (then widest, then as given).
        shared.sort_by_key(|&(i, [w, h])| (std::cmp::Reverse(h), std::cmp::Reverse(w), i));
        let area: u64 = shared.iter().map(|(_, [w, h])| *w as u64 * *h as u64).sum();
        let widest = shared.iter().map(|(_, [w, _])| *w).max().unwrap_or(0);
        let narrowest = widest.max((area as f64).sqrt() as u32).min(max_side);
        // Widths from the narrowest a page could have up to the largest, 5% apart: the packing
        // is cheap beside the bake, and the best width depends on the sizes.
        let mut widths = vec![narrowest];
        while let Some(&last) = widths.last().filter(|w| **w < max_side) {
            widths.push((last + (last / 20).max(1)).min(max_side));
        }
        let mut best: Option<((usize, u64), Filled)> = None;
        for width in widths {
            let filled = fill(&shared, width, max_side);
            let cover: u64 = filled
                .pages
                .iter()
                .map(|[w, h]| *w as u64 * *h as u64)
                .sum();
            // Fewer pages first, then less area.
            let key = (filled.pages.len(), cover);
            if best.as_ref().is_none_or(|(k, _)| key < *k) {
                best = Some((key, filled));
            }
        }
        let mut page_sizes = Vec::new();
        if let Some((_, Filled { at, pages })) = best {
            for (&(i, _), (page, [x, y])) in shared.iter().zip(at) {
                placements[i] = Placement {
                    page,
                    offset: [x + GUTTER, y + GUTTER],
                };
            }
            page_sizes = pages;
        }
        for i in alone {
            placements[i] = Placement {
                page: page_sizes.len(),
                offset: [0, 0],
            };
            page_sizes.push(sizes[i]);
        }
        Self {
            pages: page_sizes,
            placements,
            sizes: sizes.to_vec(),
        }
    }

    /// Whether map `map` shares its page (and so has a gutter).
    fn shares_page(&self, map: usize) -> bool {
        self.pages[self.placements[map].page] != self.sizes[map]
    }

    /// Bevy's `Lightmap::uv_rect` of map `map`: min x, min y, max x, max y of its texels in its
    /// page's UV.
    pub fn uv_rect(&self, map: usize) -> [f32; 4] {
        let Placement { page, offset } = self.placements[map];
        let [pw, ph] = self.pages[page].map(f64::from);
        let [w, h] = self.sizes[map];
        let [x, y] = offset;
        [
            x as f64 / pw,
            y as f64 / ph,
            (x + w) as f64 / pw,
            (y + h) as f64 / ph,
        ]
        .map(|v| v as f32)
    }

    /// Page `page` of the maps in the order they were packed (`maps[k]` of `sizes[k]`), read
    /// texel by texel without being assembled ([`PageView`]): what the files are encoded from.
    pub fn view<'a>(&'a self, page: usize, maps: &'a [&'a Lightmap]) -> PageView<'a> {
        let [pw, ph] = self.pages[page];
        let mut owners = vec![u32::MAX; pw as usize * ph as usize];
        for (k, map) in maps.iter().enumerate() {
            let placement = self.placements[k];
            if placement.page != page || map.width == 0 || map.height == 0 {
                continue;
            }
            let gutter = if self.shares_page(k) { GUTTER } else { 0 };
            let [x0, y0] = placement.offset.map(|o| (o - gutter) as usize);
            for y in y0..y0 + (map.height + 2 * gutter) as usize {
                let row = y * pw as usize;
                owners[row + x0..row + x0 + (map.width + 2 * gutter) as usize].fill(k as u32);
            }
        }
        PageView {
            layout: self,
            maps,
            width: pw,
            height: ph,
            owners,
        }
    }

    /// Page `page` assembled as one lightmap (see [`Self::view`]).
    pub fn compose(&self, page: usize, maps: &[&Lightmap]) -> Lightmap {
        let view = self.view(page, maps);
        let count = view.owners.len();
        Lightmap {
            width: view.width,
            height: view.height,
            texels: (0..count).map(|i| view.texel(i)).collect(),
            covered: (0..count).map(|i| view.covered(i)).collect(),
        }
    }
}

/// A page read texel by texel from the maps on it: each map's texels at its offset, its gutter
/// repeating its edge, zero between. Costs 4 bytes a texel (which map owns it), not a page of
/// texels: a 4,096-texel page of `Lightmap` would hold 420 MB while its files are written.
pub struct PageView<'a> {
    layout: &'a PageLayout,
    maps: &'a [&'a Lightmap],
    pub width: u32,
    pub height: u32,
    /// Per texel, the map whose texel or gutter it is (`u32::MAX`: none).
    owners: Vec<u32>,
}

impl PageView<'_> {
    /// The map that owns page texel `index` (row by row), and the map's texel it shows.
    fn source(&self, index: usize) -> Option<(&Lightmap, usize, bool)> {
        let k = self.owners[index];
        if k == u32::MAX {
            return None;
        }
        let map = self.maps[k as usize];
        let [ox, oy] = self.layout.placements[k as usize].offset.map(i64::from);
        let (x, y) = (
            (index % self.width as usize) as i64 - ox,
            (index / self.width as usize) as i64 - oy,
        );
        let inside = x >= 0 && y >= 0 && x < map.width as i64 && y < map.height as i64;
        let (x, y) = (
            x.clamp(0, map.width as i64 - 1) as usize,
            y.clamp(0, map.height as i64 - 1) as usize,
        );
        Some((map, y * map.width as usize + x, inside))
    }

    /// Page texel `index` (row by row, top row first).
    pub fn texel(&self, index: usize) -> DVec3 {
        self.source(index)
            .map_or(DVec3::ZERO, |(map, at, _)| map.texels[at])
    }

    /// Whether page texel `index` is a texel a triangle covers (not a gutter's, not between).
    pub fn covered(&self, index: usize) -> bool {
        self.source(index)
            .is_some_and(|(map, at, inside)| inside && map.covered[at])
    }
}

/// The `size` texels from `offset` cut out of `page` (a lightmap file read whole): the inverse
/// of [`PageLayout::compose`] for the map placed there.
pub fn cut_out(page: &Lightmap, offset: [u32; 2], size: [u32; 2]) -> Result<Lightmap, String> {
    let [x0, y0] = offset;
    let [w, h] = size;
    if x0.checked_add(w).is_none_or(|x| x > page.width)
        || y0.checked_add(h).is_none_or(|y| y > page.height)
    {
        return Err(format!(
            "a {w}×{h} lightmap at ({x0}, {y0}) does not fit its {}×{} page",
            page.width, page.height
        ));
    }
    let mut texels = Vec::with_capacity(w as usize * h as usize);
    let mut covered = Vec::with_capacity(texels.capacity());
    for y in y0..y0 + h {
        let start = y as usize * page.width as usize + x0 as usize;
        texels.extend_from_slice(&page.texels[start..start + w as usize]);
        covered.extend_from_slice(&page.covered[start..start + w as usize]);
    }
    Ok(Lightmap {
        width: w,
        height: h,
        texels,
        covered,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(width: u32, height: u32, seed: f64) -> Lightmap {
        let texels: Vec<DVec3> = (0..width * height)
            .map(|i| DVec3::new(seed, i as f64, (i % width) as f64))
            .collect();
        Lightmap {
            width,
            height,
            covered: vec![true; texels.len()],
            texels,
        }
    }

    fn overlaps(a: ([u32; 2], [u32; 2]), b: ([u32; 2], [u32; 2])) -> bool {
        let ((ax, ay), (aw, ah)) = ((a.0[0], a.0[1]), (a.1[0], a.1[1]));
        let ((bx, by), (bw, bh)) = ((b.0[0], b.0[1]), (b.1[0], b.1[1]));
        ax < bx + bw && bx < ax + aw && ay < by + bh && by < ay + ah
    }

    #[test]
    fn packed_maps_stay_inside_their_pages_with_their_gutters_and_never_overlap() {
        let sizes: Vec<[u32; 2]> = (0..60u32)
            .map(|i| [1 + (i * 37) % 120, 1 + (i * 53) % 90])
            .chain([[500, 20], [20, 500], [508, 508], [509, 3]])
            .collect();
        let max_side = 512;
        let layout = PageLayout::pack(&sizes, max_side);
        assert_eq!(layout, PageLayout::pack(&sizes, max_side), "deterministic");
        for (k, p) in layout.placements.iter().enumerate() {
            let page = layout.pages[p.page];
            assert!(page[0] <= max_side && page[1] <= max_side, "{page:?}");
            let g = if layout.shares_page(k) { GUTTER } else { 0 };
            // The map and its gutter lie inside the page.
            assert!(p.offset[0] >= g && p.offset[1] >= g);
            assert!(p.offset[0] + sizes[k][0] + g <= page[0]);
            assert!(p.offset[1] + sizes[k][1] + g <= page[1]);
            for (j, q) in layout.placements.iter().enumerate().skip(k + 1) {
                if q.page != p.page {
                    continue;
                }
                let with_gutter = |i: usize, at: &Placement| {
                    (
                        at.offset.map(|o| o - GUTTER),
                        sizes[i].map(|s| s + 2 * GUTTER),
                    )
                };
                assert!(
                    !overlaps(with_gutter(k, p), with_gutter(j, q)),
                    "maps {k} and {j} overlap"
                );
            }
        }
        // The 509-wide map cannot share with a gutter: a page of its own, its own size.
        let alone = &layout.placements[63];
        assert_eq!(layout.pages[alone.page], [509, 3]);
        assert_eq!(alone.offset, [0, 0]);
        // 60 small maps and two long ones fill far fewer pages than maps.
        assert!(layout.pages.len() <= 4, "{} pages", layout.pages.len());
        let area: u64 = sizes.iter().map(|s| s[0] as u64 * s[1] as u64).sum();
        let pages: u64 = layout.pages.iter().map(|s| s[0] as u64 * s[1] as u64).sum();
        assert!(area as f64 / pages as f64 > 0.6, "{area} of {pages}");
    }

    #[test]
    fn a_composed_page_gives_each_map_back_and_its_gutter_repeats_the_map_edge() {
        let maps = [map(5, 3, 1.0), map(2, 7, 2.0), map(4, 4, 3.0)];
        let sizes: Vec<[u32; 2]> = maps.iter().map(|m| [m.width, m.height]).collect();
        let layout = PageLayout::pack(&sizes, 64);
        assert_eq!(layout.pages.len(), 1);
        let refs: Vec<&Lightmap> = maps.iter().collect();
        let page = layout.compose(0, &refs);
        for (k, m) in maps.iter().enumerate() {
            let at = layout.placements[k].offset;
            let back = cut_out(&page, at, sizes[k]).unwrap();
            assert_eq!(back.texels, m.texels);
            // A bilinear read half a texel outside the map's corner sees the corner texel.
            let [x, y] = at.map(|o| o as usize - 1);
            assert_eq!(page.texels[y * page.width as usize + x], m.texels[0]);
            assert!(!page.covered[y * page.width as usize + x]);
            // The rectangle is the map's texels in the page's UV.
            let [u0, v0, u1, v1] = layout.uv_rect(k);
            assert!((u0 * page.width as f32 - at[0] as f32).abs() < 1e-4);
            assert!((v0 * page.height as f32 - at[1] as f32).abs() < 1e-4);
            assert!(((u1 - u0) * page.width as f32 - m.width as f32).abs() < 1e-4);
            assert!(((v1 - v0) * page.height as f32 - m.height as f32).abs() < 1e-4);
        }
        assert!(cut_out(&page, [page.width - 1, 0], [2, 1]).is_err());
    }

    #[test]
    fn one_page_per_map_is_the_per_instance_layout() {
        let layout = PageLayout::one_per_map(&[[3, 4], [5, 6]]);
        assert_eq!(layout.pages, vec![[3, 4], [5, 6]]);
        assert_eq!(layout.uv_rect(1), [0.0, 0.0, 1.0, 1.0]);
        let m = map(5, 6, 0.0);
        assert_eq!(layout.compose(1, &[&map(3, 4, 0.0), &m]).texels, m.texels);
    }
}
