//! The live dashboard: a static page embedded in the binary (no CDN, works offline)
//! with uPlot vendored in `dashboard/` under its MIT licence, and the example specs
//! as presets. It reads the API like any client, with the token the user gives it.

use axum::extract::Path;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;

/// (file, media type, contents) of the page and its assets.
const ASSETS: &[(&str, &str, &str)] = &[
    ("dashboard.js", "text/javascript", include_str!("dashboard/dashboard.js")),
    ("dashboard.css", "text/css", include_str!("dashboard/dashboard.css")),
    ("uPlot.iife.min.js", "text/javascript", include_str!("dashboard/uPlot.iife.min.js")),
    ("uPlot.min.css", "text/css", include_str!("dashboard/uPlot.min.css")),
    ("uPlot.LICENSE", "text/plain", include_str!("dashboard/uPlot.LICENSE")),
];

/// The examples a user starts from, quickest first.
const PRESETS: &[(&str, &str)] = &[
    ("quick-couette", include_str!("../../examples/quick-couette.json")),
    ("fig3-layered", include_str!("../../examples/fig3-layered.json")),
    // the paper's start: the figures' runs restart from this job (README, "The paper's cases")
    ("paper-order", include_str!("../../examples/paper/order.json")),
    ("box-elastic", include_str!("../../examples/box-elastic.json")),
    ("box-cooling", include_str!("../../examples/box-cooling.json")),
    ("lees-edwards-glass", include_str!("../../examples/lees-edwards-glass.json")),
];

/// `/`, `/assets/{file}` and `/presets`: open without a token (they hold no data).
pub fn router() -> Router {
    Router::new()
        .route("/", get(|| async { page("text/html; charset=utf-8", include_str!("dashboard/index.html")) }))
        .route("/assets/{file}", get(asset))
        .route("/presets", get(|| async { page("application/json", &presets()) }))
}

fn page(kind: &'static str, body: &str) -> Response {
    ([(header::CONTENT_TYPE, kind), (header::CACHE_CONTROL, "no-cache")], body.to_owned()).into_response()
}

async fn asset(Path(file): Path<String>) -> Response {
    match ASSETS.iter().find(|(name, ..)| *name == file) {
        Some((_, kind, body)) => page(kind, body),
        None => (StatusCode::NOT_FOUND, "no such asset").into_response(),
    }
}

/// The most centres a preset's snapshots stream, for the structure view.
const PRESET_POSITIONS: u32 = 2000;

/// The presets as one JSON object, in the order above. Those with layer profiles
/// also stream a decimated snapshot at each profile time, so the page can draw the
/// Y–Z projection (added here: the paper's ordering spec is also the paper study's,
/// whose cases it must not change).
fn presets() -> String {
    let profiles = "\"profiles\": {";
    let with_positions = format!("{profiles}\"positions\": {PRESET_POSITIONS}, ");
    let entries: Vec<String> = PRESETS
        .iter()
        .map(|(name, spec)| {
            let spec =
                if spec.contains("\"positions\"") { spec.to_string() } else { spec.replace(profiles, &with_positions) };
            format!("{}: {}", serde_json::json!(name), spec.trim())
        })
        .collect();
    format!("{{{}}}", entries.join(",\n"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{Capacity, JobSpec};

    /// Every preset is a spec the service accepts, so the page never offers a broken one.
    #[test]
    fn every_preset_is_a_valid_spec() {
        let all: serde_json::Map<String, serde_json::Value> = serde_json::from_str(&presets()).unwrap();
        assert_eq!(all.len(), PRESETS.len());
        for (name, spec) in PRESETS {
            let parsed = JobSpec::from_json(spec).unwrap_or_else(|e| panic!("{name}: {e:?}"));
            parsed.validate(Capacity::default()).unwrap_or_else(|e| panic!("{name}: {e:?}"));
        }
        // the paper's ordering run streams its snapshots for the structure view
        let order = JobSpec::from_json(&all["paper-order"].to_string()).unwrap();
        assert_eq!(order.observe.profiles.positions, Some(PRESET_POSITIONS));
        order.validate(Capacity::default()).unwrap();
    }
}
