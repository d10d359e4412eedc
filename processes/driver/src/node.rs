//! The driver's loop: ground truth in, velocity command and mission state out.

use anyhow::Context;
use std::path::Path;
use vantage_driver::{DriverConfig, RouteFollower, parse_route_csv};
use vantage_geometry::Pose2;
use vantage_msg::services::{CMD_VEL, GROUND_TRUTH, MISSION};
use vantage_msg::{MissionPhase, Termination};
use vantage_runtime::{Stage, StageArgs};
use vantage_world::Environment;

pub fn run(args: &StageArgs, route_file: Option<&Path>) -> anyhow::Result<()> {
    let config: DriverConfig = args.load_config()?;
    config.validate().map_err(|e| anyhow::anyhow!("{}", e.within(&args.stage_name)))?;
    let route = match (route_file, &config.route) {
        (Some(path), _) => {
            let text =
                std::fs::read_to_string(path).with_context(|| format!("cannot read route {}", path.display()))?;
            parse_route_csv(&text, &path.display().to_string())?
        }
        (None, Some(route)) => route.clone(),
        (None, None) => Environment::resolve(&args.env)?.route,
    };
    anyhow::ensure!(!route.is_empty(), "the route is empty");
    let mut follower = RouteFollower::new(&config, route);

    let mut stage = Stage::new(args)?;
    let mut ground_truth = stage.input(&GROUND_TRUTH)?;
    let mut cmd_vel = stage.output(&CMD_VEL)?;
    let mut mission = stage.output(&MISSION)?;
    stage.ready()?;
    stage.run_loop(|_, tick| {
        let Some(gt) = ground_truth.latest(tick)? else { return Ok(()) };
        let gt = gt.payload();
        let cmd = follower.step(&Pose2::new(gt.pose.x_m, gt.pose.y_m, gt.pose.yaw_rad));
        cmd_vel.publish(tick, gt.header.publish_ns, |m| {
            m.linear_mps = cmd.linear_mps;
            m.angular_radps = cmd.angular_radps;
        })?;
        mission.publish(tick, gt.header.publish_ns, |m| {
            m.phase = if cmd.done { MissionPhase::Done } else { MissionPhase::Route }.code();
            m.done = u8::from(cmd.done);
            m.completed = u8::from(cmd.done);
            m.termination = if cmd.done { Termination::Completed } else { Termination::Running }.code();
            m.n_reached[3] = cmd.n_reached as u32;
        })?;
        Ok(())
    })
}
