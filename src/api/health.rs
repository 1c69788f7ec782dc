//! `GET /healthz`, `GET /readyz` and `GET /metrics`.

use axum::Json;
use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::IntoResponse;
use serde::Serialize;
use utoipa::ToSchema;

use super::AppState;
use super::error::{ApiError, Code};
use super::metrics::SensorFigures;

/// A health answer.
#[derive(Debug, Serialize, ToSchema)]
pub struct Health {
    /// `ok` (alive) or `ready`.
    pub status: String,
    /// Jobs waiting to run, in the whole store (every replica's queue).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub queue_depth: Option<u64>,
    /// Jobs running on this replica.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub running: Option<usize>,
}

/// Whether the process is alive.
#[utoipa::path(get, path = "/healthz", tag = "health",
    responses((status = 200, description = "Alive", body = Health)))]
pub async fn healthz() -> Json<Health> {
    Json(Health {
        status: "ok".into(),
        queue_depth: None,
        running: None,
    })
}

/// Whether the service can take work: the job store answers and the runner is up.
#[utoipa::path(get, path = "/readyz", tag = "health",
    responses(
        (status = 200, description = "Ready", body = Health),
        (status = 503, description = "The job store does not answer, or the service is shutting down", body = super::Problem, content_type = "application/problem+json")))]
pub async fn readyz(State(state): State<AppState>) -> Result<Json<Health>, ApiError> {
    if state.runner.is_shutting_down() {
        return Err(ApiError::unavailable(
            Code::ShuttingDown,
            "the service is shutting down",
            10,
        ));
    }
    let store = state.runner.store().clone();
    tokio::task::spawn_blocking(move || store.ping())
        .await
        .map_err(ApiError::internal)?
        .map_err(|e| ApiError::unavailable(Code::StoreUnavailable, e.to_string(), 5))?;
    Ok(Json(Health {
        status: "ready".into(),
        queue_depth: Some(state.runner.queue_depth().await?),
        running: Some(state.runner.running()),
    }))
}

/// Prometheus metrics: requests by route and status with latency histograms, jobs by state,
/// queue depth, simulated seconds computed.
#[utoipa::path(get, path = "/metrics", tag = "health",
    responses((status = 200, description = "Prometheus text exposition format", body = String, content_type = "text/plain")))]
pub async fn metrics(State(state): State<AppState>) -> Result<impl IntoResponse, ApiError> {
    let store = state.runner.store().clone();
    let machines = state.machines.clone();
    let (counts, figures) = tokio::task::spawn_blocking(move || {
        // One query for every sensor's latest, kept where the machine still has the sensor.
        let named: std::collections::HashMap<String, crate::machines::Machine> = machines
            .machines()?
            .into_iter()
            .map(|m| (m.id.clone(), m))
            .collect();
        let mut figures: Vec<SensorFigures> = machines
            .latest_everywhere()?
            .iter()
            .filter_map(|latest| {
                let machine = named.get(&latest.machine_id)?;
                machine.spec.sensor(&latest.sensor)?;
                let evidence = crate::machines::sensor_evidence(
                    machines.as_ref(),
                    &latest.machine_id,
                    &latest.sensor,
                );
                Some(evidence.map(|e| SensorFigures::of(&machine.spec.name, latest, e)))
            })
            .collect::<Result<_, _>>()?;
        figures.sort_by(|a, b| (&a.machine, &a.sensor).cmp(&(&b.machine, &b.sensor)));
        Ok::<_, crate::store::StoreError>((store.count_by_state()?, figures))
    })
    .await
    .map_err(ApiError::internal)??;
    let mut text = super::metrics::render(&counts, &state.runner, &figures);
    super::metrics::render_diagnoses(&mut text, state.diagnoses.counts());
    Ok((
        StatusCode::OK,
        [(header::CONTENT_TYPE, "text/plain; version=0.0.4")],
        text,
    ))
}
