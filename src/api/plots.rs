//! `GET /v1/jobs/{id}/plots/{kind}.svg`: a succeeded job's result drawn as SVG.

use axum::extract::{Path, State};
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use utoipa::IntoParams;

use super::AppState;
use super::error::{ApiError, Code, Problem};
use super::extract::ApiQuery;
use super::jobs::succeeded_job;
use crate::diagnosis::DiagnosisReport;
use crate::jobs::JobRequest;
use crate::plot::{
    AmplitudeScale, CascadeStyle, PlotError, PlotKind, PlotOptions, plot_cascade, plot_diagnosis,
    plot_simulation,
};
use crate::signal::{Spectrum, Window};
use crate::simulation::{Channel, MAX_CASCADE_POINTS, SimulationResult};

/// The media type of the plots.
pub(super) const SVG: &str = "image/svg+xml";

/// How to draw.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct PlotQuery {
    /// The channel, as `7y`; for an orbit the node (`7`, or `7x`/`7y`). Default: the first
    /// recorded (for an orbit, the rubbing node).
    #[param(pattern = r"^[0-9]{1,9}[xyXY]?$")]
    pub channel: Option<String>,
    /// Amplitude axis of a spectrum or a waterfall cascade: `linear` (default) or `log`.
    #[param(value_type = Option<AmplitudeScale>)]
    pub scale: Option<String>,
    /// A cascade as `waterfall` (default: a spectrum line per speed) or `heatmap` (speed ×
    /// frequency, dB as colour).
    #[param(value_type = Option<CascadeStyle>)]
    pub style: Option<String>,
    /// The cascade point whose spectrum is drawn, from 0 (default: the middle one). At most
    /// 999: a cascade has at most 1000 points.
    #[param(maximum = 999)]
    pub point: Option<usize>,
    /// A cascade over a measured run-up's speeds: `model` (default), the simulated cascade,
    /// or `measured`, the run-up's. A measured run-up's cascade alone is `measured` only.
    #[param(pattern = "^(model|measured)$")]
    pub source: Option<String>,
}

/// Which cascade of a job is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Source {
    Model,
    Measured,
}

impl PlotQuery {
    fn options(self) -> Result<(PlotOptions, Option<Source>), ApiError> {
        let source = match self.source.as_deref() {
            None => None,
            Some("model") => Some(Source::Model),
            Some("measured") => Some(Source::Measured),
            Some(other) => {
                return Err(ApiError::new(
                    Code::BadQuery,
                    format!("source: {other:?} is not one of model, measured"),
                )
                .with_field("source"));
            }
        };
        let mut options = PlotOptions::default();
        if let Some(text) = self.channel {
            match text.parse::<u32>() {
                Ok(node) => options.node = Some(node),
                Err(_) => {
                    options.channel = Some(text.parse::<Channel>().map_err(|reason| {
                        ApiError::new(Code::BadQuery, reason).with_field("channel")
                    })?);
                }
            }
        }
        if let Some(scale) = self.scale {
            options.scale = scale.parse()?;
        }
        if let Some(style) = self.style {
            options.style = style.parse()?;
        }
        if let Some(point) = self.point
            && point >= MAX_CASCADE_POINTS
        {
            return Err(ApiError::new(Code::BadQuery,
                format!("point: a cascade has at most {MAX_CASCADE_POINTS} points, counted from 0; got {point}"),
            )
            .with_field("point"));
        }
        options.point = self.point;
        Ok((options, source))
    }
}

/// A succeeded job drawn as SVG: `spectrum` (labelled peaks; the full spectrum line needs a
/// simulation run with `include_waveforms`), `orbit` and `waveform` (a simulation with
/// `include_waveforms`), `cascade` and `tracks` (a cascade; `spectrum` of a cascade draws one
/// point). Amplitudes in µm, frequencies in Hz, speeds in rpm.
#[utoipa::path(get, path = "/v1/jobs/{id}/plots/{file}", tag = "jobs",
    params(
        ("id" = String, Path, description = "The job's id"),
        ("file" = String, Path, pattern = r"^(spectrum|cascade|tracks|orbit|waveform)\.svg$",
            description = "The plot: spectrum.svg, cascade.svg, tracks.svg, orbit.svg or waveform.svg"),
        PlotQuery),
    responses(
        (status = 200, description = "The plot", content_type = "image/svg+xml", body = String),
        (status = 400, description = "An unknown plot or option", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such job, channel or point", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The job has not succeeded, or this plot is not drawn from its kind", body = Problem, content_type = "application/problem+json")))]
pub async fn get_plot(
    State(state): State<AppState>,
    Path((id, file)): Path<(String, String)>,
    ApiQuery(query): ApiQuery<PlotQuery>,
) -> Result<Response, ApiError> {
    let kind = file
        .strip_suffix(".svg")
        .ok_or_else(|| {
            ApiError::new(
                Code::BadPlot,
                format!("file: plots are SVG, named KIND.svg (spectrum.svg, …); got {file:?}"),
            )
            .with_field("file")
        })?
        .parse::<PlotKind>()
        .map_err(|e| ApiError::new(Code::BadPlot, e.to_string()).with_field("file"))?;
    let (options, source) = query.options()?;
    let record = succeeded_job(&state, &id, "its plots").await?;
    let store = state.runner.store().clone();
    let svg = tokio::task::spawn_blocking(move || -> Result<String, ApiError> {
        let result = record
            .result
            .ok_or_else(|| ApiError::internal("a succeeded job without a result"))?;
        let request: JobRequest =
            serde_json::from_value(record.request).map_err(ApiError::internal)?;
        match request {
            JobRequest::Simulation { system, .. } => {
                let mut result: SimulationResult =
                    serde_json::from_value(result).map_err(ApiError::internal)?;
                // The samples are kept apart from the result: put them back to draw them.
                for (index, channel) in result.channels.iter_mut().enumerate() {
                    channel.samples = store.waveform(&id, index)?;
                }
                Ok(plot_simulation(&result, Some(&system), kind, &options)?)
            }
            JobRequest::Cascade { measured, .. } => {
                let drawn = match (source, measured) {
                    (Some(Source::Measured), Some(measured)) => *measured,
                    (Some(Source::Measured), None) => {
                        return Err(ApiError::new(
                            Code::PlotUnavailable,
                            "source: this cascade was simulated over given speeds, with no measured run-up beside it",
                        )
                        .with_field("source"));
                    }
                    _ => serde_json::from_value(result).map_err(ApiError::internal)?,
                };
                Ok(plot_cascade(&drawn, kind, &options)?)
            }
            JobRequest::MeasuredCascade { measured } => {
                if source == Some(Source::Model) {
                    return Err(ApiError::new(
                        Code::PlotUnavailable,
                        "source: this is a measured run-up's cascade alone; give a machine (preset or system) with the upload for the model's beside it",
                    )
                    .with_field("source"));
                }
                Ok(plot_cascade(&measured, kind, &options)?)
            }
            JobRequest::Diagnosis { diagnosis, .. } => {
                if kind != PlotKind::Spectrum {
                    return Err(PlotError::WrongResult {
                        kind: kind.as_str(),
                        needs: "a simulation or a cascade",
                        from: "a diagnosis (it has spectrum.svg only)",
                    }
                    .into());
                }
                let report: DiagnosisReport =
                    serde_json::from_value(result).map_err(ApiError::internal)?;
                let spectrum =
                    Spectrum::new(&diagnosis.samples, diagnosis.sample_rate_hz, Window::Hann);
                Ok(plot_diagnosis(&report, &spectrum, options.scale)?)
            }
        }
    })
    .await
    .map_err(ApiError::internal)??;
    Ok(([(header::CONTENT_TYPE, HeaderValue::from_static(SVG))], svg).into_response())
}
