//! The return failsafe, for one vehicle ([`Fleet::return_one`]) or every vehicle not landed
//! ([`Fleet::return_all`], on Ctrl-C and fatal errors), confirmed by telemetry: RTL, NAV_LAND
//! where it is if RTL is refused, a disarm if it is still on the ground; then the wait until it
//! is down and disarmed. The flight home and landing fall back to it for a vehicle found
//! outside OFFBOARD.

use super::command::{self, arm_command, COMMAND_TIMEOUT_S, LAND, RTL};
use super::shared::Shared;
use super::vehicle::Telemetry;
use super::{Fleet, FleetError};
use swarm_px4::{lock, FlightMode, LandedState};
use tokio::task::JoinSet;

impl Fleet {
    /// The failsafe for one vehicle: RTL (LAND where it is if RTL is refused, disarm if still
    /// on the ground), then waits until it is down and disarmed.
    pub async fn return_one(&self, vehicle: usize) -> Result<(), FleetError> {
        self.shared.check_index(vehicle)?;
        self.shared.return_one(vehicle).await
    }

    /// Failsafe for Ctrl-C and fatal errors: every vehicle not landed returns (RTL, or LAND
    /// if RTL is refused) and lands; waits until all are down and disarmed or
    /// `return_timeout_s` passed. Failures are logged, since there is nobody left to tell.
    pub async fn return_all(&self) {
        let mut all = JoinSet::new();
        for v in 0..self.vehicles() {
            if lock(&self.shared.vehicles[v].telemetry).landed_and_disarmed() {
                lock(&self.shared.vehicles[v].stream).stop();
                continue;
            }
            let shared = self.shared.clone();
            all.spawn(async move { (v, shared.return_one(v).await) });
        }
        while let Some(joined) = all.join_next().await {
            match joined {
                Ok((v, Ok(()))) => {
                    tracing::info!(vehicle = v, addr = %self.shared.addr(v), "returned: landed and disarmed")
                }
                Ok((_, Err(e))) => tracing::warn!("return failed: {e}"),
                Err(e) => tracing::error!("return task failed: {e}"),
            }
        }
    }
}

impl Shared {
    /// Brings `vehicle` down: disarm if it is still on the ground, else RTL (LAND where it is
    /// if RTL is refused); then waits until it is down and disarmed.
    pub(super) async fn return_one(&self, vehicle: usize) -> Result<(), FleetError> {
        let addr = self.addr(vehicle);
        let t = self.telemetry(vehicle);
        if t.landed_state == LandedState::OnGround && t.armed {
            command::run(self, vehicle, arm_command(false), |t| !t.armed, COMMAND_TIMEOUT_S).await?;
        } else {
            let returning = |t: &Telemetry| {
                matches!(t.mode(), Some(FlightMode::AutoRtl | FlightMode::AutoLand)) || t.landed_and_disarmed()
            };
            if let Err(e) = command::run(self, vehicle, RTL, returning, COMMAND_TIMEOUT_S).await {
                tracing::warn!(vehicle, %addr, "{e}; landing where it is");
                let landing = |t: &Telemetry| t.mode() == Some(FlightMode::AutoLand) || t.landed_and_disarmed();
                command::run(self, vehicle, LAND, landing, COMMAND_TIMEOUT_S).await?;
            }
        }
        lock(&self.vehicles[vehicle].stream).stop();
        self.wait_down(vehicle, self.config.return_timeout_s, "return").await
    }
}
