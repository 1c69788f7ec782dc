//! `rotordiag healthcheck`: asks a running service's `/healthz`, for a container's
//! HEALTHCHECK (the runtime image has no curl), with the client the `machine` commands use.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::time::Duration;

/// Asks the service listening on `listen` (an unspecified address means this host) and
/// succeeds when `/healthz` answers 200 within `timeout`.
pub fn check(listen: SocketAddr, timeout: Duration) -> Result<(), String> {
    let mut address = listen;
    if address.ip().is_unspecified() {
        address.set_ip(IpAddr::V4(Ipv4Addr::LOCALHOST));
    }
    super::client::healthcheck(&format!("http://{address}"), timeout)
        .map_err(|e| format!("{address}/healthz: {e}"))
}
