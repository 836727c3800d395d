//! The viewer layout, written as blueprint records (Rerun 0.36.3's
//! blueprint store) rather than through the SDK's `Blueprint` builder: the
//! builder cannot set view properties on 2-D or time-series views (visual
//! bounds, legends) and gives every view a random id. Here every container
//! and view has an id derived from its name, so the layout of a recording
//! is a pure function of its scene.
//!
//! ```text
//! ┌────────────────────────────────────┬─────────────────────────────┐
//! │                                    │ [Control] [Sonar] [Error]   │
//! │   map: bounds fitted to the path   │  lateral y                  │
//! │   and the boards, with a margin    │  heading θ'                 │
//! │                                    │  curvature κ                │
//! ├────────────────────────────────────┤  speed V                    │
//! │ events (text log, full width)      │                             │
//! └────────────────────────────────────┴─────────────────────────────┘
//! ```
//!
//! The blueprint and selection panels start collapsed and the time panel
//! collapsed to its bar, following the data (a saved recording opens at
//! its end, the whole run drawn).
//!
//! Invariants (tests below): ids are valid UUIDs, distinct, and the same
//! for the same name; every container's contents name logged entities of
//! the blueprint.

use rerun::RecordingStream;
use rerun::RecordingStreamBuilder;
use rerun::RecordingStreamError;
use rerun::blueprint::components::{
    ActiveTab, AutoLayout, AutoViews, ColumnShare, ContainerKind, Corner2D, IncludedContent,
    PanelState, PlayState, QueryExpression, RootContainer, RowShare, ViewClass,
};
use rerun::blueprint::components::{
    TextLogColumn as TextLogColumnComponent, TimelineColumn as TimelineColumnComponent,
};
use rerun::blueprint::datatypes::{TextLogColumn, TextLogColumnKind, TimelineColumn};
use rerun::external::re_log_types::{BlueprintActivationCommand, LogMsg};
use rerun::external::re_sdk_types::blueprint::archetypes::{
    ContainerBlueprint, PanelBlueprint, PlotLegend, TextLogColumns, TimePanelBlueprint,
    ViewBlueprint, ViewContents, ViewportBlueprint, VisualBounds2D,
};

use crate::paths;
use crate::series::{FRAME, LOG_TIME};

/// The region of the map to show (global frame, metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapBounds {
    pub min_m: [f64; 2],
    pub max_m: [f64; 2],
}

impl MapBounds {
    /// The smallest box holding `points`, grown by `margin_fraction` of
    /// its larger side on every side (at least `min_margin_m`); `None`
    /// without a finite point.
    pub fn around(
        points: impl IntoIterator<Item = [f64; 2]>,
        margin_fraction: f64,
        min_margin_m: f64,
    ) -> Option<Self> {
        let mut min = [f64::INFINITY; 2];
        let mut max = [f64::NEG_INFINITY; 2];
        for p in points.into_iter().filter(|p| p[0].is_finite() && p[1].is_finite()) {
            for k in 0..2 {
                min[k] = min[k].min(p[k]);
                max[k] = max[k].max(p[k]);
            }
        }
        if !min[0].is_finite() {
            return None;
        }
        let side = (max[0] - min[0]).max(max[1] - min[1]);
        let margin = (side * margin_fraction).max(min_margin_m);
        Some(Self {
            min_m: [min[0] - margin, min[1] - margin],
            max_m: [max[0] + margin, max[1] + margin],
        })
    }
}

/// A view of the layout.
#[derive(Debug, Clone)]
struct ViewSpec {
    key: &'static str,
    class: &'static str,
    name: String,
    origin: String,
    contents: Vec<String>,
    /// Legend in the top right corner (time series).
    legend: bool,
    bounds: Option<MapBounds>,
    /// Text log: the `log_time` and `frame` columns, level and body only
    /// (the entity-path column is clipped to its header's width; the kind
    /// leads the body instead).
    text_columns: bool,
}

/// A container of the layout.
#[derive(Debug, Clone)]
struct ContainerSpec {
    key: &'static str,
    kind: ContainerKind,
    name: Option<&'static str>,
    children: Vec<Node>,
    shares: Vec<f32>,
    active_tab: Option<&'static str>,
}

#[derive(Debug, Clone)]
enum Node {
    View(ViewSpec),
    Container(ContainerSpec),
}

/// A UUID from a name: two FNV-1a hashes, with the version and variant
/// bits of a version-8 ("custom") UUID.
pub fn stable_uuid(name: &str) -> [u8; 16] {
    let fnv = |seed: u64| {
        name.bytes().fold(seed, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
    };
    let mut bytes = [0u8; 16];
    bytes[..8].copy_from_slice(&fnv(0xcbf2_9ce4_8422_2325).to_be_bytes());
    bytes[8..].copy_from_slice(&fnv(0x8422_2325_cbf2_9ce4).to_be_bytes());
    bytes[6] = (bytes[6] & 0x0f) | 0x80;
    bytes[8] = (bytes[8] & 0x3f) | 0x80;
    bytes
}

/// [`stable_uuid`] in the hyphenated text form of blueprint entity paths.
pub fn stable_id(name: &str) -> String {
    let b = stable_uuid(name);
    let hex =
        |r: std::ops::Range<usize>| b[r].iter().map(|x| format!("{x:02x}")).collect::<String>();
    format!("{}-{}-{}-{}-{}", hex(0..4), hex(4..6), hex(6..8), hex(8..10), hex(10..16))
}

impl Node {
    fn path(&self) -> String {
        match self {
            Node::View(v) => format!("view/{}", stable_id(v.key)),
            Node::Container(c) => format!("container/{}", stable_id(c.key)),
        }
    }

    fn log(&self, rec: &RecordingStream) -> Result<(), RecordingStreamError> {
        let path = self.path();
        match self {
            Node::View(v) => {
                let queries = v.contents.iter().map(|q| QueryExpression(q.clone().into()));
                rec.log(format!("{path}/ViewContents"), &ViewContents::new(queries))?;
                rec.log(
                    path.as_str(),
                    &ViewBlueprint::new(ViewClass(v.class.into()))
                        .with_display_name(v.name.as_str())
                        .with_space_origin(v.origin.as_str()),
                )?;
                if let Some(b) = v.bounds {
                    let range = rerun::datatypes::Range2D {
                        x_range: rerun::datatypes::Range1D([b.min_m[0], b.max_m[0]]),
                        y_range: rerun::datatypes::Range1D([b.min_m[1], b.max_m[1]]),
                    };
                    rec.log(
                        format!("{path}/VisualBounds2D"),
                        &VisualBounds2D::new(rerun::blueprint::components::VisualBounds2D(range)),
                    )?;
                }
                if v.text_columns {
                    let column = |kind, visible: bool| {
                        TextLogColumnComponent(TextLogColumn { visible: visible.into(), kind })
                    };
                    let timeline = |name: &str, visible: bool| {
                        TimelineColumnComponent(TimelineColumn {
                            visible: visible.into(),
                            timeline: name.into(),
                        })
                    };
                    rec.log(
                        format!("{path}/TextLogColumns"),
                        &TextLogColumns::new()
                            .with_timeline_columns([
                                timeline(LOG_TIME, true),
                                timeline(FRAME, false),
                            ])
                            .with_text_log_columns([
                                column(TextLogColumnKind::LogLevel, true),
                                column(TextLogColumnKind::Body, true),
                                column(TextLogColumnKind::EntityPath, false),
                            ]),
                    )?;
                }
                if v.legend {
                    rec.log(
                        format!("{path}/PlotLegend"),
                        &PlotLegend::new().with_corner(Corner2D::RightTop).with_visible(true),
                    )?;
                }
            }
            Node::Container(c) => {
                for child in &c.children {
                    child.log(rec)?;
                }
                let mut arch = ContainerBlueprint::new(c.kind).with_contents(
                    c.children.iter().map(|child| IncludedContent(child.path().into())),
                );
                if let Some(name) = c.name {
                    arch = arch.with_display_name(name);
                }
                let shares = c.shares.iter().copied();
                arch = match c.kind {
                    ContainerKind::Horizontal => {
                        arch.with_col_shares(shares.map(|s| ColumnShare(s.into())))
                    }
                    ContainerKind::Vertical => {
                        arch.with_row_shares(shares.map(|s| RowShare(s.into())))
                    }
                    _ => arch,
                };
                if let Some(tab) = c.active_tab {
                    let tab = c.children.iter().find(|n| match n {
                        Node::View(v) => v.key == tab,
                        Node::Container(k) => k.key == tab,
                    });
                    if let Some(tab) = tab {
                        arch = arch.with_active_tab(ActiveTab(tab.path().as_str().into()));
                    }
                }
                rec.log(path.as_str(), &arch)?;
            }
        }
        Ok(())
    }
}

/// A time-series view of everything under `origin`.
fn series(key: &'static str, name: &str, origin: &str) -> Node {
    Node::View(ViewSpec {
        key,
        class: "TimeSeries",
        name: name.to_string(),
        origin: format!("/{origin}"),
        contents: vec!["+ $origin/**".into()],
        legend: true,
        bounds: None,
        text_columns: false,
    })
}

fn vertical(key: &'static str, name: &'static str, children: Vec<Node>) -> Node {
    let shares = vec![1.0; children.len()];
    Node::Container(ContainerSpec {
        key,
        kind: ContainerKind::Vertical,
        name: Some(name),
        children,
        shares,
        active_tab: None,
    })
}

/// The layout of a recording whose map shows `bounds`.
fn tree(bounds: Option<MapBounds>) -> Node {
    let map = Node::View(ViewSpec {
        key: "map",
        class: "2D",
        name: "Map".into(),
        origin: format!("/{}", paths::MAP),
        contents: vec!["+ $origin/**".into()],
        legend: false,
        bounds,
        text_columns: false,
    });
    let events = Node::View(ViewSpec {
        key: "events",
        class: "TextLog",
        name: "Events".into(),
        origin: format!("/{}", paths::EVENTS),
        contents: vec!["+ $origin/**".into()],
        legend: false,
        bounds: None,
        text_columns: true,
    });
    let control = vertical(
        "control",
        "Control",
        vec![
            series("lateral", "Lateral position y [m]", paths::LATERAL),
            series("heading", "Relative heading θ' [deg]", paths::HEADING),
            series("curvature", "Curvature κ [1/m]", paths::CURVATURE),
            series("speed", "Speed V [m/s]", paths::SPEED),
        ],
    );
    let sonar = vertical(
        "sonar",
        "Sonar",
        vec![
            series("range", "Ranges [m]: raw, fitted line ends", paths::RANGE),
            series("gradient", "Gradient b1 [m/m]", paths::GRADIENT),
            series("in_notch", "In notch", paths::NOTCH),
        ],
    );
    let error = vertical(
        "error",
        "Estimate − truth",
        vec![
            series("error_xy", "Estimate − truth, x and y [m]", paths::ERROR_XY),
            series("error_heading", "Estimate − truth, θ [deg]", paths::ERROR_HEADING),
        ],
    );
    let odometry = vertical(
        "odometry",
        "Odometry",
        vec![series("adaptation", "E_d, E_b estimated on line", paths::ADAPTATION)],
    );
    let tabs = Node::Container(ContainerSpec {
        key: "plots",
        kind: ContainerKind::Tabs,
        name: Some("Plots"),
        children: vec![control, sonar, error, odometry],
        shares: Vec::new(),
        active_tab: Some("control"),
    });
    let left = Node::Container(ContainerSpec {
        key: "left",
        kind: ContainerKind::Vertical,
        name: None,
        children: vec![map, events],
        shares: vec![3.0, 1.0],
        active_tab: None,
    });
    Node::Container(ContainerSpec {
        key: "root",
        kind: ContainerKind::Horizontal,
        name: None,
        children: vec![left, tabs],
        shares: vec![1.15, 1.0],
        active_tab: None,
    })
}

/// The blueprint messages of the layout, for application `app_id`.
fn messages(
    app_id: rerun::ApplicationId,
    bounds: Option<MapBounds>,
) -> Result<Vec<LogMsg>, RecordingStreamError> {
    let (rec, storage) = RecordingStreamBuilder::new(app_id).blueprint().memory()?;
    // The viewer identifies blueprint data by this timeline.
    rec.set_time_sequence("blueprint", 0);
    let root = tree(bounds);
    root.log(&rec)?;
    rec.log(
        "viewport",
        &ViewportBlueprint::new()
            .with_root_container(RootContainer(rerun::datatypes::Uuid {
                bytes: stable_uuid("root"),
            }))
            .with_auto_layout(AutoLayout(false.into()))
            .with_auto_views(AutoViews(false.into())),
    )?;
    rec.log("blueprint_panel", &PanelBlueprint::new().with_state(PanelState::Collapsed))?;
    rec.log("selection_panel", &PanelBlueprint::new().with_state(PanelState::Collapsed))?;
    rec.log(
        "time_panel",
        &TimePanelBlueprint::new()
            .with_state(PanelState::Collapsed)
            .with_timeline(LOG_TIME)
            .with_play_state(PlayState::Following),
    )?;
    Ok(storage.take())
}

/// Send the layout to `recording` and make it the active and default
/// blueprint of its application.
pub fn send(
    recording: &RecordingStream,
    bounds: Option<MapBounds>,
) -> Result<(), RecordingStreamError> {
    let app_id = recording
        .store_info()
        .map(|info| info.application_id().clone())
        .unwrap_or_else(|| rerun::ApplicationId::from("agvtool"));
    let msgs = messages(app_id, bounds)?;
    let Some(blueprint_id) = msgs.iter().find_map(|m| match m {
        LogMsg::SetStoreInfo(info) => Some(info.info.store_id.clone()),
        _ => None,
    }) else {
        return Ok(());
    };
    recording.send_blueprint(
        msgs,
        BlueprintActivationCommand { blueprint_id, make_active: true, make_default: true },
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn walk(n: &Node, out: &mut Vec<String>) {
        out.push(n.path());
        if let Node::Container(c) = n {
            assert!(!c.children.is_empty(), "{} is empty", c.key);
            if matches!(c.kind, ContainerKind::Horizontal | ContainerKind::Vertical) {
                assert_eq!(c.shares.len(), c.children.len(), "{}", c.key);
            }
            for child in &c.children {
                walk(child, out);
            }
        }
    }

    #[test]
    fn ids_are_stable_distinct_uuids() {
        let mut paths = Vec::new();
        walk(&tree(None), &mut paths);
        let n = paths.len();
        for p in &paths {
            let id = p.rsplit('/').next().unwrap();
            let parts: Vec<usize> = id.split('-').map(str::len).collect();
            assert_eq!(parts, [8, 4, 4, 4, 12], "{id}");
            assert!(id.chars().all(|c| c.is_ascii_hexdigit() || c == '-'), "{id}");
            assert_eq!(id.as_bytes()[14], b'8', "version nibble of {id}");
        }
        paths.sort();
        paths.dedup();
        assert_eq!(paths.len(), n, "two nodes share an id");
        assert_eq!(stable_id("map"), stable_id("map"));
        assert_ne!(stable_id("map"), stable_id("mab"));
    }

    #[test]
    fn bounds_hold_the_points_with_a_margin() {
        let b = MapBounds::around([[0.0, 0.0], [2.9, 2.9], [1.0, -0.5]], 0.05, 0.3).unwrap();
        assert_eq!(b.min_m, [-0.3, -0.8]);
        assert!((b.max_m[0] - 3.2).abs() < 1e-12 && (b.max_m[1] - 3.2).abs() < 1e-12);
        assert!(MapBounds::around([[f64::NAN, 0.0]], 0.05, 0.3).is_none());
    }
}
