//! Crate-level tests: the file format's errors, the built-in environments, ray casting and the
//! raster.
#![allow(clippy::unwrap_used)]

use super::*;

#[test]
fn probe() {
    let cases = [
        "name = \"x\"\nwidth_m = 20\nheight_m = 20\nfoo = 1\n[robot_start]\nx = 1\ny = 1\n",
        "name = \"x\"\nwidth_m = \"a\"\nheight_m = 20\n[robot_start]\nx = 1\ny = 1\n",
        "name = \"x\"\nwidth_m = 20\n[robot_start]\nx = 1\ny = 1\n",
        "name = \"x\"\nwidth_m = 20\nheight_m = 20\n[robot_start]\nx = 1\n",
        "name = \"x\"\nwidth_m = 20\nheight_m = 20\n[robot_start]\nx = 1\ny = 1\n[[furniture]]\nkind = \"desk\"\ncenter = [1, 2, 3]\nsize=[1,1]\nheight_m=1\n",
        "name = \"x\"\nwidth_m = 20\nheight_m = 20\n[robot_start]\nx = 1\ny = 1\n[[furniture]]\nkind = \"desk\"\ncenter = [1, 2]\nsize=[1,1]\n",
        "name = \"x\"\nwidth_m = 20\nheight_m = 20\n[robot_start]\nx = 1\ny = 1\n[[furniture]]\nkind = \"desk\"\ncenter = [1, 2]\ncolour = 3\nsize=[1,1]\n",
        "name = \"x\"\nwidth_m = 20\nheight_m = 20\n[robot_start]\nx = 1\ny = 1\n[[objects]]\nclass = \"pottedplant\"\ncenter = [1, 2]\nsize=[1,1,1]\n",
        "name = \"x\"\nwidth_m = 20\nheight_m = 20\n[robot_start]\nx = 1\ny = 1\nz = 1\n",
        "name = \"x\"\nwidth_m = 20\nheight_m = 20\n[robot_start]\nx = 1\ny = 1\n[[walls]]\npoints = 3\n",
        "name = \"x\"\nwidth_m = 20\nheight_m = 20\n[robot_start]\nx = 1\ny = \n",
    ];
    for c in cases {
        println!(
            "{:?}",
            Environment::from_toml_str(c, "t.toml")
                .err()
                .map(|e| e.to_string())
        );
    }
}
