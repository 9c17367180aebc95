//! Marking: which elements refinement splits and why — contacts (certain jumps, before any
//! solve), then after each solve the light's departure from a linear model, a change of
//! visibility of the sources that light an element, and (where elements carry direct light)
//! the field's departure from the exact direct light.

use super::*;

/// The fewest smooth neighbours whose differences can depart from a fitted plane (two fix it).
const MIN_FIT_NEIGHBOURS: usize = 3;

/// Luminance of linear Rec. 709 RGB (ITU-R BT.709): what a difference in light is measured in.
fn luminance(c: DVec3) -> f64 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

impl AdaptiveMesh<'_> {
    /// Elements partly sealed — another surface lies against some of them but not all (the
    /// outline of a box on a floor, of a light panel under a ceiling) — where the irradiance
    /// jumps from nothing to something. Geometry only: used before the first solve.
    pub fn mark_contacts(&self) -> Marks {
        let elements = &self.discretization.elements;
        let scored: Vec<Option<f64>> = elements
            .par_iter()
            .enumerate()
            .map(|(j, e)| {
                if self.frozen[j] {
                    return None;
                }
                let sealed = sealed_fraction(e, self.geometry, self.gap);
                // Or a surface lying against it nearer its centroid than its edges are: one
                // smaller than the element, between the sample points.
                let size = e.area.sqrt();
                let partly = (sealed > 0.0 && sealed < 1.0 - 1e-9)
                    || (sealed == 0.0
                        && self
                            .contacts(e, size)
                            .against
                            .is_some_and(|d| d < 0.5 * size));
                // The larger the sealed share, the larger the jump the element averages away.
                partly.then_some(0.5 + sealed)
            })
            .collect();
        let marked = scored
            .into_iter()
            .enumerate()
            .filter_map(|(j, s)| Some((j as u32, s?, Reason::Contact)))
            .collect();
        self.ordered(marked)
    }

    /// Marks by gradient, visibility and (with `direct`) direct-light error, from a solve on
    /// this mesh: per element the irradiance the texels interpolate (`field`: the indirect
    /// part, or all of it when the elements carry direct light) and its radiosity B, whose
    /// brightest patches are the visibility sources (an emitter's own emission, known from
    /// `scene`, among them only when the elements carry direct light, i.e. `direct` is given).
    ///
    /// One function, long: the three criteria share each element's neighbours, fit and sources,
    /// gathered once per element inside one parallel pass; split apart they would gather them
    /// three times.
    pub fn mark(
        &self,
        scene: &Scene,
        field: &[DVec3],
        radiosity: &[DVec3],
        direct: Option<DirectCheck>,
    ) -> Marks {
        let emitters_are_sources = direct.is_some();
        let d = &self.discretization;
        let elements = &d.elements;
        assert_eq!(field.len(), elements.len(), "one value per element");
        let level: Vec<f64> = field.iter().map(|h| luminance(*h)).collect();
        let (mut weighted, mut area) = (0.0, 0.0);
        for (j, e) in elements.iter().enumerate() {
            if !self.frozen[j] {
                weighted += level[j] * e.area;
                area += e.area;
            }
        }
        let mean = if area > 0.0 { weighted / area } else { 0.0 };
        let threshold = self.settings.gradient_threshold * mean;
        if threshold <= 0.0 || !threshold.is_finite() {
            return Marks::default();
        }

        // Gradient: nodal means over smooth neighbours at each vertex.
        let quantum = self.gap * 1e-4;
        let key = |p: DVec3| {
            let q = (p / quantum).round();
            [q.x as i64, q.y as i64, q.z as i64]
        };
        let mut at_vertex: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
        for (j, e) in elements.iter().enumerate() {
            for v in e.vertices() {
                at_vertex.entry(key(*v)).or_default().push(j as u32);
            }
        }
        let smooth = SMOOTHING_ANGLE_DEGREES.to_radians().cos() - 1e-9;

        // Visibility sources: the brightest patches; their own emission counts only when the
        // elements carry direct light (otherwise it is exact per texel).
        // B_own = π L_e: the part of a patch's radiosity that it emits.
        let own_scale = if emitters_are_sources {
            0.0
        } else {
            std::f64::consts::PI
        };
        let mut sources: Vec<(usize, f64, f64)> = d
            .patches
            .iter()
            .enumerate()
            .filter_map(|(p, patch)| {
                let range = patch.first_element as usize
                    ..(patch.first_element + patch.element_count) as usize;
                let mut sum = 0.0;
                for j in range {
                    let e = &elements[j];
                    let own = scene.surfaces[e.surface as usize].emission * own_scale;
                    sum += luminance((radiosity[j] - own).max(DVec3::ZERO)) * e.area;
                }
                let b = sum / patch.area.max(1e-300);
                (sum > 0.0).then_some((p, sum, b))
            })
            .collect();
        sources.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        sources.truncate(self.settings.visibility_sources);
        let source_points: Vec<(DVec3, &Patch, f64)> = sources
            .iter()
            .map(|&(p, _, b)| {
                let patch = &d.patches[p];
                (centroid(&patch.vertices), patch, b)
            })
            .collect();

        let scored: Vec<Option<(f64, Reason)>> = elements
            .par_iter()
            .enumerate()
            .map(|(j, e)| {
                if self.frozen[j] {
                    return None;
                }
                // Gradient: the field reconstructs light that varies linearly exactly (the
                // gradient nodal rule, on any mesh), so what it gets wrong is what departs from
                // a linear model: the
                // largest |ΔE_k − ∇E · d_k| over the neighbours k (offset d_k, difference ΔE_k)
                // once the gradient ∇E that best fits them is taken out. A steep but even ramp
                // scores nothing; a bend, a penumbra or a peak does.
                let mut neighbours: Vec<u32> = e
                    .vertices()
                    .iter()
                    .flat_map(|v| at_vertex[&key(*v)].iter().copied())
                    .filter(|&k| {
                        k as usize != j && elements[k as usize].normal.dot(e.normal) >= smooth
                    })
                    .collect();
                neighbours.sort_unstable();
                neighbours.dedup();
                // Luminance differences in every channel: one fit serves.
                let offsets: Vec<(DVec3, DVec3)> = neighbours
                    .iter()
                    .map(|&k| {
                        let k = k as usize;
                        (
                            elements[k].centroid - e.centroid,
                            DVec3::splat(level[k] - level[j]),
                        )
                    })
                    .collect();
                // Fewer than three neighbours cannot show a departure from a plane (two fix one
                // exactly), and an element with none is a constant in the field — a light
                // panel, a box's face one element wide: there the score is how far the light
                // of the brightest patches strays across it from its mean.
                let gradient = if neighbours.len() < MIN_FIT_NEIGHBOURS {
                    self.source_variation(e, &source_points)
                } else {
                    let fitted =
                        least_squares_gradient(e.normal, &offsets, GradientFit::Anchored)[0];
                    offsets
                        .iter()
                        .fold(0.0f64, |m, &(d, x)| m.max((x.x - fitted.dot(d)).abs()))
                };
                // Direct: where the elements carry direct light, its interpolation error can be
                // measured, not guessed — at four points inside the element (its vertices a
                // quarter of the way in, not the points its mean was taken at), the largest
                // |E_field − E_exact| of the direct part.
                let direct_error = direct.as_ref().map_or(0.0, |check| {
                    e.vertices()
                        .iter()
                        .map(|v| {
                            let x = *v + (e.centroid - *v) * 0.25;
                            let field = check.field.sample(e.surface as usize, x);
                            let exact = (check.exact)(x, e.normal, e.surface);
                            (luminance(field) - luminance(exact)).abs()
                        })
                        .fold(0.0f64, f64::max)
                });
                let visibility = self.visibility_change(e, &source_points);
                // Near a corner or an object's foot the irradiance varies on the scale of the
                // distance d to it: over an element of size h > d by up to its own level, so
                // the interpolation error is of order E_e (1 − d/h).
                let size = e.area.sqrt();
                let contact = self.contacts(e, size).corner.map_or(0.0, |d| {
                    self.settings.contact_weight * level[j] * (1.0 - d / size)
                });
                let (score, reason) = [
                    (gradient, Reason::Gradient),
                    (visibility, Reason::Visibility),
                    (contact, Reason::Contact),
                    (direct_error, Reason::Direct),
                ]
                .into_iter()
                .fold(
                    (0.0, Reason::Gradient),
                    |best, c| if c.0 > best.0 { c } else { best },
                );
                (score > threshold).then_some((score, reason))
            })
            .collect();
        let marked = scored
            .into_iter()
            .enumerate()
            .filter_map(|(j, s)| s.map(|(score, reason)| (j as u32, score, reason)))
            .collect();
        self.ordered(marked)
    }

    /// The nearest other surfaces within `size` of the element's centroid: one lying against
    /// its front (facing back at it, within the sealing gap), and one reaching in front of it
    /// from elsewhere (a wall at a corner, the side of an object standing on it).
    fn contacts(&self, e: &Element, size: f64) -> Contacts {
        nearest_contacts(
            self.geometry,
            e.centroid,
            e.normal,
            e.surface,
            size,
            self.gap,
        )
    }

    /// Half the range, over the element's corners, of the unoccluded irradiance from the
    /// visibility sources, Σ_j B_j F(x_c → j) (Lambert's point-to-polygon form factor): the most
    /// a constant misses of the light those patches cast across it.
    fn source_variation(&self, e: &Element, sources: &[(DVec3, &Patch, f64)]) -> f64 {
        let (mut low, mut high) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in e.vertices() {
            let corner = *v + (e.centroid - *v) * 0.05;
            let irradiance: f64 = sources
                .iter()
                .filter(|(_, patch, _)| patch.surface != e.surface)
                .map(|&(_, patch, b)| {
                    b * point_to_polygon_form_factor(corner, e.normal, &patch.vertices)
                })
                .sum();
            low = low.min(irradiance);
            high = high.max(irradiance);
        }
        if high > low { 0.5 * (high - low) } else { 0.0 }
    }

    /// The irradiance (luminance) from the sources whose visibility changes across `e`: what a
    /// shadow boundary there can take away; 0 when every corner sees every source alike.
    fn visibility_change(&self, e: &Element, sources: &[(DVec3, &Patch, f64)]) -> f64 {
        let corners: Vec<DVec3> = e
            .vertices()
            .iter()
            .map(|v| *v + (e.centroid - *v) * 0.05 + e.normal * (0.01 * self.gap))
            .collect();
        let mut lost = 0.0f64;
        for &(target, patch, b) in sources {
            if patch.surface == e.surface || e.normal.dot(target - e.centroid) <= self.gap {
                continue;
            }
            let mut seen = corners.iter().map(|&c| {
                let to = target - c;
                let distance = to.length();
                !self.geometry.occluded(
                    c,
                    to / distance,
                    distance * (1.0 - 1e-6),
                    [Some(e.surface), Some(patch.surface)],
                )
            });
            let first = seen.next().unwrap_or(true);
            if seen.any(|s| s != first) {
                lost += b * point_to_polygon_form_factor(e.centroid, e.normal, &patch.vertices);
            }
        }
        lost
    }
}

/// Whether the surface's front hemisphere holds nothing: rays from stratified points in
/// stratified cosine-weighted directions all escape, and no punctual light reaches any point.
pub(super) fn faces_nothing(
    vertices: &[DVec3],
    surface: u32,
    geometry: &ReceiverSet,
    lights: &[PunctualLight],
    gap: f64,
) -> bool {
    let normal = crate::core::geometry::newell(vertices).normalize_or_zero();
    if normal == DVec3::ZERO {
        return false;
    }
    let frame = Frame::from_normal(normal);
    let centre = centroid(vertices);
    // A hair in front, so a surface lying against this one (behind or in front) is decided by
    // its side, not by a tie at distance zero.
    let mut points = vec![centre + normal * (0.01 * gap)];
    points.extend(
        vertices
            .iter()
            .map(|v| *v + (centre - *v) * 0.1 + normal * (0.01 * gap)),
    );
    points.into_iter().all(|p| {
        !lights.iter().any(|l| l.irradiance(p, normal).is_some())
            && hemisphere_strata(&frame, 4, 8)
                .all(|d| geometry.nearest_hit(p, d, Some(surface)).is_none())
    })
}
