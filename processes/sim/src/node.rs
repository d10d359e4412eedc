//! The simulator's loop: it owns the clock. Each tick it applies the newest velocity command,
//! steps the body, publishes odometry, ground truth and collisions, then the tick itself, and
//! waits for every participant (lockstep) or for the tick's wall-clock deadline (real time).

use vantage_geometry::Pose2;
use vantage_msg::Pose2Msg;
use vantage_msg::services::{CMD_VEL, CONTACT, GROUND_TRUTH, ODOMETRY};
use vantage_runtime::{Input, Stage, StageArgs, StageError, Tick};
use vantage_sim::{Sim, SimConfig, VelocityCmd};
use vantage_world::Environment;

/// A command older than this (simulated time) is not applied: the robot stops, as a real base
/// does when its controller goes quiet.
const CMD_TIMEOUT_NS: u64 = 500_000_000;

fn pose_msg(p: &Pose2) -> Pose2Msg {
    Pose2Msg { x_m: p.x, y_m: p.y, yaw_rad: p.yaw }
}

/// Keeps the newest velocity command ready at `tick`, with its stamp.
fn take_commands(
    cmd_vel: &mut Input<vantage_msg::VelocityCmd>,
    tick: &Tick,
    last_cmd: &mut Option<(VelocityCmd, u64)>,
) -> Result<(), StageError> {
    for s in cmd_vel.take(tick)? {
        let c = s.payload();
        let head_tilt_down_rad = (c.head != 0).then_some(c.head_tilt_down_rad);
        *last_cmd = Some((
            VelocityCmd { linear_mps: c.linear_mps, angular_radps: c.angular_radps, head_tilt_down_rad },
            c.header.stamp_ns,
        ));
    }
    Ok(())
}

pub fn run(args: &StageArgs) -> anyhow::Result<()> {
    let mut config: SimConfig = args.load_config()?;
    config.seed = args.stream_seed(1);
    config.apply_robot(&args.robot()?);
    config.validate().map_err(|e| anyhow::anyhow!("{}", e.within(&args.stage_name)))?;
    let env = Environment::resolve(&args.env)?;
    let mut sim = Sim::new(&env, &config);
    let period_ns = (1e9 / config.tick_hz).round() as u64;

    let mut stage = Stage::new_clock_owner(args)?;
    let mut cmd_vel = stage.input(&CMD_VEL)?;
    let mut odometry = stage.output(&ODOMETRY)?;
    let mut ground_truth = stage.output(&GROUND_TRUTH)?;
    let mut contact = stage.output(&CONTACT)?;
    stage.ready()?;
    stage.wait_for_start()?;

    let mut last_cmd: Option<(VelocityCmd, u64)> = None;
    let mut n = 0u64;
    let mut stopping = false;
    loop {
        let tick = stage.begin_tick(n, period_ns, stopping);
        take_commands(&mut cmd_vel, &tick, &mut last_cmd)?;
        let cmd = match last_cmd {
            Some((cmd, stamp)) if tick.sim_time_ns.saturating_sub(stamp) <= CMD_TIMEOUT_NS => cmd,
            _ => VelocityCmd::default(),
        };
        let state = if n == 0 { sim.state() } else { sim.step(cmd) };
        let source = tick.woke_ns;
        odometry.publish(&tick, source, |m| {
            m.pose = pose_msg(&state.odometry);
            m.linear_mps = state.odom_twist.linear_mps;
            m.angular_radps = state.odom_twist.angular_radps;
            m.head_tilt_down_rad = state.head_tilt_down_rad;
        })?;
        ground_truth.publish(&tick, source, |m| {
            m.pose = pose_msg(&state.ground_truth);
            m.linear_mps = state.true_twist.linear_mps;
            m.angular_radps = state.true_twist.angular_radps;
            m.collisions_total = state.collisions_total;
            m.in_contact = u8::from(state.in_contact);
            m.head_tilt_down_rad = state.head_tilt_down_rad;
        })?;
        if state.new_collision {
            eprintln!(
                "sim: collision {} at t = {:.2} s, pose {:?}",
                state.collisions_total,
                tick.time_s(),
                state.ground_truth
            );
            contact.publish(&tick, source, |m| {
                m.pose = pose_msg(&state.ground_truth);
                m.collisions_total = state.collisions_total;
            })?;
        }
        stage.publish_tick(&tick)?;
        stage.tick_done(&tick)?;
        // In real time commands are taken as they arrive; the newest applies at the next step.
        stage.wait_for_acks_taking(&tick, |t| take_commands(&mut cmd_vel, t, &mut last_cmd))?;
        if stopping {
            break;
        }
        stopping = stage.stop_requested()?.is_some();
        n += 1;
    }
    stage.report_extra("collisions", f64::from(sim.state().collisions_total));
    stage.finish(n)?;
    Ok(())
}
