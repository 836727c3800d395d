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

use crate::paths;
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
    pub fn log_styles(rec: &RecordingStream, style: MapStyle) -> Result<(), SendError> {
        rec.log_static(
            paths::ESTIMATE_OUTLINE,
            &LineStrips2D::update_fields().with_colors([style.estimate]),
        )
        .map_err(stream_err(paths::ESTIMATE_OUTLINE))?;
        rec.log_static(
            paths::ESTIMATE_HEADING,
            &Arrows2D::update_fields().with_colors([style.estimate]),
        )
        .map_err(stream_err(paths::ESTIMATE_HEADING))?;
        rec.log_static(paths::ESTIMATE_BAND, &Boxes2D::update_fields().with_colors([style.band]))
            .map_err(stream_err(paths::ESTIMATE_BAND))?;
        rec.log_static(
            paths::ESTIMATE_HEADING_BAND,
            &Arrows2D::update_fields().with_colors([style.band]),
        )
        .map_err(stream_err(paths::ESTIMATE_HEADING_BAND))?;
        rec.log_static(
            paths::TRUTH_OUTLINE,
            &LineStrips2D::update_fields().with_colors([style.truth]),
        )
        .map_err(stream_err(paths::TRUTH_OUTLINE))?;
        rec.log_static(paths::TRUTH_HEADING, &Arrows2D::update_fields().with_colors([style.truth]))
            .map_err(stream_err(paths::TRUTH_HEADING))?;
        rec.log_static(paths::SENSOR_RAYS, &Arrows2D::update_fields().with_colors([style.ray]))
            .map_err(stream_err(paths::SENSOR_RAYS))?;
        rec.log_static(
            paths::LINE_ENDS,
            &Points2D::update_fields().with_colors([style.fit]).with_radii([0.015]),
        )
        .map_err(stream_err(paths::LINE_ENDS))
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

    pub fn send(&mut self, rec: &RecordingStream) -> Result<(), SendError> {
        if !self.estimate.is_empty() {
            let n = self.estimate.len();
            let index = self.estimate.take_columns();
            let outlines = LineStrips2D::new(std::mem::take(&mut self.outlines))
                .columns_of_unit_batches()
                .map_err(serialize_err(paths::ESTIMATE_OUTLINE))?;
            rec.send_columns(paths::ESTIMATE_OUTLINE, index.clone(), outlines)
                .map_err(stream_err(paths::ESTIMATE_OUTLINE))?;
            let arrows = Arrows2D::from_vectors(std::mem::take(&mut self.headings))
                .with_origins(std::mem::take(&mut self.positions))
                .columns_of_unit_batches()
                .map_err(serialize_err(paths::ESTIMATE_HEADING))?;
            rec.send_columns(paths::ESTIMATE_HEADING, index.clone(), arrows)
                .map_err(stream_err(paths::ESTIMATE_HEADING))?;
            let bands = Boxes2D::from_mins_and_sizes(
                std::mem::take(&mut self.band_mins),
                std::mem::take(&mut self.band_sizes),
            )
            .columns_of_unit_batches()
            .map_err(serialize_err(paths::ESTIMATE_BAND))?;
            rec.send_columns(paths::ESTIMATE_BAND, index.clone(), bands)
                .map_err(stream_err(paths::ESTIMATE_BAND))?;
            let heading_bands = Arrows2D::from_vectors(std::mem::take(&mut self.heading_bands))
                .with_origins(std::mem::take(&mut self.heading_band_origins))
                .columns(std::iter::repeat_n(2, n))
                .map_err(serialize_err(paths::ESTIMATE_HEADING_BAND))?;
            rec.send_columns(paths::ESTIMATE_HEADING_BAND, index.clone(), heading_bands)
                .map_err(stream_err(paths::ESTIMATE_HEADING_BAND))?;
            let rays = Arrows2D::from_vectors(std::mem::take(&mut self.ray_vectors))
                .with_origins(std::mem::take(&mut self.ray_origins))
                .columns(std::mem::take(&mut self.ray_counts))
                .map_err(serialize_err(paths::SENSOR_RAYS))?;
            rec.send_columns(paths::SENSOR_RAYS, index.clone(), rays)
                .map_err(stream_err(paths::SENSOR_RAYS))?;
            let ends = Points2D::new(std::mem::take(&mut self.line_ends))
                .columns(std::mem::take(&mut self.line_end_counts))
                .map_err(serialize_err(paths::LINE_ENDS))?;
            rec.send_columns(paths::LINE_ENDS, index, ends)
                .map_err(stream_err(paths::LINE_ENDS))?;
        }
        if !self.truth.is_empty() {
            let index = self.truth.take_columns();
            let outlines = LineStrips2D::new(std::mem::take(&mut self.truth_outlines))
                .columns_of_unit_batches()
                .map_err(serialize_err(paths::TRUTH_OUTLINE))?;
            rec.send_columns(paths::TRUTH_OUTLINE, index.clone(), outlines)
                .map_err(stream_err(paths::TRUTH_OUTLINE))?;
            let arrows = Arrows2D::from_vectors(std::mem::take(&mut self.truth_headings))
                .with_origins(std::mem::take(&mut self.truth_positions))
                .columns_of_unit_batches()
                .map_err(serialize_err(paths::TRUTH_HEADING))?;
            rec.send_columns(paths::TRUTH_HEADING, index, arrows)
                .map_err(stream_err(paths::TRUTH_HEADING))?;
        }
        Ok(())
    }
}
