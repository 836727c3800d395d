//! Column buffers for the per-frame map entities (vehicle outlines,
//! heading arrows, error bands, sensor rays, line ends), sent with
//! `send_columns` like the time series: logging them row by row cost ~90 %
//! of the sink's time. Colours and radii are logged once, statically
//! ([`MapBuffer::log_styles`]); the columns carry only geometry.
//!
//! Invariant: every estimate column has one row per buffered frame
//! (`estimate.len()`); the truth columns one per frame with truth; ray and
//! line-end columns one *list* per frame, possibly empty, so stale rays
//! vanish when datproc does not run.

use rerun::datatypes::Rgba32;
use rerun::{Arrows2D, Boxes2D, LineStrips2D, Points2D, RecordingStream};

use crate::paths::EntityPaths;
use crate::series::{Index, SendError, serialize_err, stream_err};

/// A pose drawn as the vehicle outline and a heading arrow.
#[derive(Debug, Clone, Copy, Default)]
pub struct PoseMarker {
    pub outline: [[f32; 2]; 5],
    pub position: [f32; 2],
    pub heading: [f32; 2],
}

/// One frame's map geometry (global frame, metres).
#[derive(Debug, Clone, Default)]
pub struct MapFrame {
    pub outline: [[f32; 2]; 5],
    pub position: [f32; 2],
    pub heading: [f32; 2],
    pub band_min: [f32; 2],
    pub band_size: [f32; 2],
    /// Heading-band arrows at θ_lo and θ_hi.
    pub heading_band: [[f32; 2]; 2],
    pub truth: Option<PoseMarker>,
    /// (origin, vector) of each sensor ray.
    pub rays: Vec<([f32; 2], [f32; 2])>,
    pub line_ends: Vec<[f32; 2]>,
}

#[derive(Debug, Default)]
pub struct MapBuffer {
    estimate: Index,
    outlines: Vec<[[f32; 2]; 5]>,
    positions: Vec<[f32; 2]>,
    headings: Vec<[f32; 2]>,
    band_mins: Vec<[f32; 2]>,
    band_sizes: Vec<[f32; 2]>,
    heading_bands: Vec<[f32; 2]>,
    heading_band_origins: Vec<[f32; 2]>,
    ray_origins: Vec<[f32; 2]>,
    ray_vectors: Vec<[f32; 2]>,
    ray_counts: Vec<usize>,
    line_ends: Vec<[f32; 2]>,
    line_end_counts: Vec<usize>,
    truth: Index,
    truth_outlines: Vec<[[f32; 2]; 5]>,
    truth_positions: Vec<[f32; 2]>,
    truth_headings: Vec<[f32; 2]>,
}

/// Colours of the map entities, logged statically.
#[derive(Debug, Clone, Copy)]
pub struct MapStyle {
    pub estimate: Rgba32,
    pub band: Rgba32,
    pub truth: Rgba32,
    pub ray: Rgba32,
    pub fit: Rgba32,
}

impl MapBuffer {
    pub fn log_styles(
        rec: &RecordingStream,
        paths: &EntityPaths,
        style: MapStyle,
    ) -> Result<(), SendError> {
        rec.log_static(
            paths.estimate_outline.as_str(),
            &LineStrips2D::update_fields()
                .with_colors([style.estimate])
                .with_draw_order(VEHICLE_DRAW_ORDER),
        )
        .map_err(stream_err(&paths.estimate_outline))?;
        rec.log_static(
            paths.estimate_heading.as_str(),
            &Arrows2D::update_fields().with_colors([style.estimate]),
        )
        .map_err(stream_err(&paths.estimate_heading))?;
        // The X/Y band as a clear outline above the trail (§4.4.2).
        rec.log_static(
            paths.estimate_band.as_str(),
            &Boxes2D::update_fields()
                .with_colors([style.band])
                .with_radii([BAND_RADIUS_M])
                .with_draw_order(VEHICLE_DRAW_ORDER),
        )
        .map_err(stream_err(&paths.estimate_band))?;
        rec.log_static(
            paths.estimate_heading_band.as_str(),
            &Arrows2D::update_fields().with_colors([style.band]),
        )
        .map_err(stream_err(&paths.estimate_heading_band))?;
        // The true pose is the log's, drawn by the baseline only.
        if paths.variant.is_none() {
            rec.log_static(
                paths.truth_outline.as_str(),
                &LineStrips2D::update_fields().with_colors([style.truth]),
            )
            .map_err(stream_err(&paths.truth_outline))?;
            rec.log_static(
                paths.truth_heading.as_str(),
                &Arrows2D::update_fields().with_colors([style.truth]),
            )
            .map_err(stream_err(&paths.truth_heading))?;
        }
        rec.log_static(
            paths.sensor_rays.as_str(),
            &Arrows2D::update_fields().with_colors([style.ray]),
        )
        .map_err(stream_err(&paths.sensor_rays))?;
        rec.log_static(
            paths.line_ends.as_str(),
            &Points2D::update_fields().with_colors([style.fit]).with_radii([0.015]),
        )
        .map_err(stream_err(&paths.line_ends))
    }

    pub fn push(&mut self, stamp_ns: u64, frame: u64, m: MapFrame) {
        self.estimate.push(stamp_ns, frame);
        self.outlines.push(m.outline);
        self.positions.push(m.position);
        self.headings.push(m.heading);
        self.band_mins.push(m.band_min);
        self.band_sizes.push(m.band_size);
        self.heading_bands.extend(m.heading_band);
        self.heading_band_origins.extend([m.position; 2]);
        self.ray_counts.push(m.rays.len());
        for (o, v) in m.rays {
            self.ray_origins.push(o);
            self.ray_vectors.push(v);
        }
        self.line_end_counts.push(m.line_ends.len());
        self.line_ends.extend(m.line_ends);
        if let Some(t) = m.truth {
            self.truth.push(stamp_ns, frame);
            self.truth_outlines.push(t.outline);
            self.truth_positions.push(t.position);
            self.truth_headings.push(t.heading);
        }
    }

    pub fn send(&mut self, rec: &RecordingStream, paths: &EntityPaths) -> Result<(), SendError> {
        if !self.estimate.is_empty() {
            let n = self.estimate.len();
            let index = self.estimate.take_columns();
            let outlines = LineStrips2D::new(std::mem::take(&mut self.outlines))
                .columns_of_unit_batches()
                .map_err(serialize_err(&paths.estimate_outline))?;
            rec.send_columns(paths.estimate_outline.as_str(), index.clone(), outlines)
                .map_err(stream_err(&paths.estimate_outline))?;
            let arrows = Arrows2D::from_vectors(std::mem::take(&mut self.headings))
                .with_origins(std::mem::take(&mut self.positions))
                .columns_of_unit_batches()
                .map_err(serialize_err(&paths.estimate_heading))?;
            rec.send_columns(paths.estimate_heading.as_str(), index.clone(), arrows)
                .map_err(stream_err(&paths.estimate_heading))?;
            let bands = Boxes2D::from_mins_and_sizes(
                std::mem::take(&mut self.band_mins),
                std::mem::take(&mut self.band_sizes),
            )
            .columns_of_unit_batches()
            .map_err(serialize_err(&paths.estimate_band))?;
            rec.send_columns(paths.estimate_band.as_str(), index.clone(), bands)
                .map_err(stream_err(&paths.estimate_band))?;
            let heading_bands = Arrows2D::from_vectors(std::mem::take(&mut self.heading_bands))
                .with_origins(std::mem::take(&mut self.heading_band_origins))
                .columns(std::iter::repeat_n(2, n))
                .map_err(serialize_err(&paths.estimate_heading_band))?;
            rec.send_columns(paths.estimate_heading_band.as_str(), index.clone(), heading_bands)
                .map_err(stream_err(&paths.estimate_heading_band))?;
            let rays = Arrows2D::from_vectors(std::mem::take(&mut self.ray_vectors))
                .with_origins(std::mem::take(&mut self.ray_origins))
                .columns(std::mem::take(&mut self.ray_counts))
                .map_err(serialize_err(&paths.sensor_rays))?;
            rec.send_columns(paths.sensor_rays.as_str(), index.clone(), rays)
                .map_err(stream_err(&paths.sensor_rays))?;
            let ends = Points2D::new(std::mem::take(&mut self.line_ends))
                .columns(std::mem::take(&mut self.line_end_counts))
                .map_err(serialize_err(&paths.line_ends))?;
            rec.send_columns(paths.line_ends.as_str(), index, ends)
                .map_err(stream_err(&paths.line_ends))?;
        }
        if !self.truth.is_empty() {
            let index = self.truth.take_columns();
            let outlines = LineStrips2D::new(std::mem::take(&mut self.truth_outlines))
                .columns_of_unit_batches()
                .map_err(serialize_err(&paths.truth_outline))?;
            rec.send_columns(paths.truth_outline.as_str(), index.clone(), outlines)
                .map_err(stream_err(&paths.truth_outline))?;
            let arrows = Arrows2D::from_vectors(std::mem::take(&mut self.truth_headings))
                .with_origins(std::mem::take(&mut self.truth_positions))
                .columns_of_unit_batches()
                .map_err(serialize_err(&paths.truth_heading))?;
            rec.send_columns(paths.truth_heading.as_str(), index, arrows)
                .map_err(stream_err(&paths.truth_heading))?;
        }
        Ok(())
    }
}

/// Duration of one piece of a [`Trail`].
pub const TRAIL_PIECE_NS: u64 = 2_000_000_000;

/// Recent pieces of a [`Trail`] kept as their own entities before they are
/// merged into one.
pub const TRAIL_RECENT_PIECES: usize = 64;

/// A track drawn only up to the time cursor: its points are cut into
/// pieces of [`TRAIL_PIECE_NS`], each logged at the time of its last point
/// to one of [`TRAIL_RECENT_PIECES`] entities used in turn
/// (`<root>/recent/00` … `<root>/recent/63`); every time those are all
/// used, the group's pieces are also logged, joined, as one entity
/// `<root>/old/00000`, `<root>/old/00001`, … By the viewer's latest-at
/// query, at any time the trail shows every piece completed by then: a
/// recent entity shows its latest piece, and the pieces it held before are
/// in an `old` entity logged before they were overwritten.
///
/// Why not one entity per piece (as before): the SDK keeps state per
/// entity path, and an 8-hour `--save` grew to 459 MiB with 28 800 of
/// them (`agvtool bench replay`; 72 MiB at 4 h with ten times fewer);
/// now the entities grow as 1/64 of the pieces.
///
/// Invariant: consecutive pieces share their joining point, so the drawn
/// trail has no breaks.
#[derive(Debug)]
pub struct Trail {
    root: String,
    color: Rgba32,
    piece: Vec<[f32; 2]>,
    piece_start_ns: u64,
    last_ns: u64,
    pieces: usize,
    /// The points of the group of recent pieces since the last `old` one.
    group: Vec<[f32; 2]>,
}

/// The entity paths a trail's piece `index` is logged to: its recent
/// slot, and the `old` entity of its group when it completes one.
pub fn trail_paths(root: &str, index: usize) -> (String, Option<String>) {
    let recent = format!("{root}/recent/{:02}", index % TRAIL_RECENT_PIECES);
    let old = (index + 1)
        .is_multiple_of(TRAIL_RECENT_PIECES)
        .then(|| format!("{root}/old/{:05}", index / TRAIL_RECENT_PIECES));
    (recent, old)
}

impl Trail {
    pub fn new(root: impl Into<String>, color: Rgba32) -> Self {
        let root = root.into();
        Self {
            root,
            color,
            piece: Vec::new(),
            piece_start_ns: 0,
            last_ns: 0,
            pieces: 0,
            group: Vec::new(),
        }
    }

    /// Add a point; when the piece is long enough, log it at the stream's
    /// current time (the caller has set it to `stamp_ns`).
    pub fn push(
        &mut self,
        rec: &RecordingStream,
        stamp_ns: u64,
        point: [f32; 2],
    ) -> Result<(), SendError> {
        if self.piece.is_empty() {
            self.piece_start_ns = stamp_ns;
        }
        self.piece.push(point);
        self.last_ns = stamp_ns;
        if stamp_ns.saturating_sub(self.piece_start_ns) >= TRAIL_PIECE_NS {
            self.flush(rec)?;
        }
        Ok(())
    }

    fn strip(&self, points: &[[f32; 2]]) -> LineStrips2D {
        LineStrips2D::new([points.to_vec()])
            .with_colors([self.color])
            .with_radii([TRAIL_RADIUS_M])
            .with_draw_order(TRAIL_DRAW_ORDER)
    }

    /// Log the piece in progress (at the current time) and start the next
    /// at its last point.
    pub fn flush(&mut self, rec: &RecordingStream) -> Result<(), SendError> {
        if self.piece.len() >= 2 {
            let (recent, old) = trail_paths(&self.root, self.pieces);
            rec.log(recent.as_str(), &self.strip(&self.piece)).map_err(stream_err(&recent))?;
            // The group's points, joined (pieces share their end points).
            let skip = usize::from(!self.group.is_empty());
            self.group.extend(self.piece.iter().skip(skip));
            if let Some(old) = old {
                rec.log(old.as_str(), &self.strip(&self.group)).map_err(stream_err(&old))?;
                let last = self.group[self.group.len() - 1];
                self.group.clear();
                self.group.push(last);
            }
            self.pieces += 1;
            let last = self.piece[self.piece.len() - 1];
            self.piece.clear();
            self.piece.push(last);
            self.piece_start_ns = self.last_ns;
        }
        Ok(())
    }

    /// Pieces logged so far.
    pub fn pieces(&self) -> usize {
        self.pieces
    }
}

/// Line radius of the band outline (m).
const BAND_RADIUS_M: f32 = 0.006;

/// Line radius of the trails (m): thin, so the demand path and the
/// correction markers stay visible.
const TRAIL_RADIUS_M: f32 = 0.006;

/// Draw orders on the map, back to front: boards and demand path, trails,
/// vehicle, correction markers.
pub const PATH_DRAW_ORDER: f32 = 10.0;
pub const TRAIL_DRAW_ORDER: f32 = 20.0;
pub const VEHICLE_DRAW_ORDER: f32 = 30.0;
pub const MARKER_DRAW_ORDER: f32 = 40.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trail_entities_grow_as_a_sixty_fourth_of_the_pieces() {
        // Eight hours of 2 s pieces.
        let pieces = 8 * 3600 / 2;
        let mut paths = std::collections::BTreeSet::new();
        for i in 0..pieces {
            let (recent, old) = trail_paths("t", i);
            paths.insert(recent);
            paths.extend(old);
        }
        assert_eq!(paths.len(), TRAIL_RECENT_PIECES + pieces / TRAIL_RECENT_PIECES);
        assert_eq!(trail_paths("t", 0), ("t/recent/00".to_string(), None));
        assert_eq!(trail_paths("t", 63), ("t/recent/63".to_string(), Some("t/old/00000".into())));
        assert_eq!(trail_paths("t", 64).0, "t/recent/00");
    }
}
