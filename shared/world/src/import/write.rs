//! The environment file's text: a header saying where it came from, then the format's tables.

use std::fmt::Write as _;

use super::furnish::Furnished;
use super::{ImportConfig, Plan, PlanWall};

/// A length as the file writes it: rounded to a micrometre, the shortest text that reads back
/// as that value (`0.85`, `3.0`).
pub(crate) fn num(x: f64) -> String {
    format!("{:?}", (x * 1e6).round() / 1e6 + 0.0)
}

fn point(p: [f64; 2]) -> String {
    format!("[{}, {}]", num(p[0]), num(p[1]))
}

/// Comment lines of at most 100 characters.
fn comment(out: &mut String, text: &str) {
    let mut line = String::from("#");
    for word in text.split_whitespace() {
        if line.len() + 1 + word.len() > 100 && line.len() > 1 {
            out.push_str(&line);
            out.push('\n');
            line = String::from("#");
        }
        line.push(' ');
        line.push_str(word);
    }
    out.push_str(&line);
    out.push('\n');
}

pub(crate) fn environment_toml(plan: &Plan, f: &Furnished, cfg: &ImportConfig) -> String {
    let mut out = String::new();
    let s = &f.stats;
    comment(&mut out, &cfg.name);
    comment(&mut out, "Imported by `vantage import`: import again rather than edit.");
    for line in &plan.source {
        comment(&mut out, line);
    }
    let share = if s.floor_m2 > 0.0 { 100.0 * s.reachable_m2 / s.floor_m2 } else { 0.0 };
    comment(
        &mut out,
        &format!(
            "Scale {}. The robot fits in {} regions with its clearance of {} m and a margin of {} m for the map's cells \
             ({} with its bare radius and the margin); it starts at the point farthest from the walls in the largest, \
             whose floor is {:.1} of the building's {:.1} m² ({share:.0}%).",
            cfg.scale,
            s.regions_m2.len(),
            num(cfg.robot.clearance_m()),
            num(cfg.reach_margin_m),
            s.regions_at_radius_m2.len(),
            s.reachable_m2,
            s.floor_m2
        ),
    );
    match &cfg.furnish {
        None => comment(&mut out, "Not furnished."),
        Some(fc) => comment(
            &mut out,
            &format!(
                "Furnished with seed {} ({} pieces and {} objects per m² reached): {} pieces ({} tall, {}-{} m), {} objects \
                 ({} on furniture, {} of them on tall furniture), each with a viewing position within {} m; no \
                 passage blocked.",
                fc.seed,
                fc.furniture_per_m2,
                fc.objects_per_m2,
                s.n_furniture,
                s.n_tall_furniture,
                fc.tall_height_m[0],
                fc.tall_height_m[1],
                s.n_objects,
                s.n_objects_on_furniture,
                s.n_objects_on_tall_furniture,
                fc.view_distance_m
            ),
        ),
    }
    let _ =
        write!(out, "\nname = \"{}\"\nwidth_m = {}\nheight_m = {}\n", cfg.name, num(plan.width_m), num(plan.height_m));
    if f.route.len() >= 2 {
        comment(&mut out, "The driver's route: from the start to the point of its region farthest from it.");
        let lines: Vec<String> = f
            .route
            .chunks(4)
            .map(|c| {
                let points: Vec<String> = c.iter().map(|&p| point(p)).collect();
                format!("    {},", points.join(", "))
            })
            .collect();
        let _ = writeln!(out, "route = [\n{}\n]", lines.join("\n"));
    }
    let _ = write!(out, "\n[robot_start]\nx = {}\ny = {}\nyaw_deg = 0.0\n", num(f.start[0]), num(f.start[1]));
    let height =
        (cfg.wall_height_m != crate::DEFAULT_WALL_HEIGHT_M).then(|| format!("height_m = {}\n", num(cfg.wall_height_m)));
    let height = height.unwrap_or_default();
    for w in &plan.walls {
        match *w {
            PlanWall::Segment { a, b, thickness_m } => {
                let _ = write!(
                    out,
                    "\n[[walls]]\npoints = [{}, {}]\nthickness_m = {}\n{height}",
                    point(a),
                    point(b),
                    num(thickness_m)
                );
            }
            PlanWall::Rect { min, max } => {
                let _ = write!(out, "\n[[walls]]\nrect = [{}, {}]\n{height}", point(min), point(max));
            }
        }
    }
    for p in &f.furniture {
        let _ = write!(
            out,
            "\n[[furniture]]\nid = \"{}\"\nkind = \"{}\"\ncenter = {}\nsize = {}\nheight_m = {}\n",
            p.id,
            p.kind.name(),
            point(p.center),
            point(p.size),
            num(p.height_m)
        );
    }
    for o in &f.objects {
        let _ = write!(out, "\n[[objects]]\nclass = \"{}\"\n", o.class);
        if let Some(i) = o.on {
            let _ = writeln!(out, "on = \"{}\"", f.furniture[i].id);
        }
        let _ = write!(
            out,
            "center = {}\nsize = [{}, {}, {}]\n",
            point(o.center),
            num(o.size[0]),
            num(o.size[1]),
            num(o.size[2])
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths_are_written_short_and_read_back_exactly() {
        assert_eq!(num(0.05 * 17.0), "0.85");
        assert_eq!(num(3.0), "3.0");
        assert_eq!(num(-0.0), "0.0");
        assert_eq!(num(12.3456789), "12.345679");
        for x in [0.85, 39.3, 1e-6, 123.456] {
            assert_eq!(num(x).parse::<f64>().unwrap(), x);
        }
    }

    #[test]
    fn comments_wrap_at_a_hundred_characters() {
        let mut out = String::new();
        comment(&mut out, &"word ".repeat(50));
        assert!(out.lines().all(|l| l.len() <= 100 && l.starts_with("# ")), "{out}");
        assert_eq!(out.lines().count(), 3);
    }
}
