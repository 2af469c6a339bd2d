"""Time the on-the-fly composition of a leader and k followers, k = 1..8.

Each follower is the formation case study (supervisor of Figure 11, planner of
Figure 9, regulation layer of Figure 6, from specs/helicopter/), its names
suffixed with its number so that the components are composable (Def. 3.1).
A leader sends every follower's supervisor the external commands of the
mission (start, start formation, end formation); each follower's collision
alarms stay external, so the followers move independently in formation and
the product grows like 3^k.

Prints, per k: components, the full product size |V_1| x ... x |V_n|, the
product modes visited (transient ones included), the modes and edges left
after collapsing, the LPs solved, the wall-clock time of the composition
(best of --repeat), product modes visited per second, and the time of the
collapse that `hhv compose` runs after it (the time-lock checks of each edge
into a transient mode; best of --repeat, each on a freshly loaded model).

    python benchmarks/bench_compose.py [--max-k 8] [--repeat 3]
"""

from __future__ import annotations

import argparse
import re
import shutil
import tempfile
import time
from pathlib import Path

from hhv.compose.product import Composer, full_product_size
from hhv.lang.loader import load

SPECS = Path(__file__).resolve().parents[1] / "specs" / "helicopter"
FOLLOWER_FILES = ("regulation.hhv", "planner_formation.hhv", "supervisor_formation.hhv")
# every name a follower declares at top level or shares with the other followers
RENAMED = (
    "Regulation", "FormationPlanner", "FormationSupervisor",
    "start", "vc", "pc", "Start_p", "Hover_p", "ReachFormation_p", "KeepFormation_p",
    "CollisionAvoidance_p", "Start_s", "Hover_s", "ReachFormation_s", "KeepFormation_s",
    "CollisionAvoidance_s", "End_s",
    "x_in", "x_out", "ref", "cmd", "r", "w", "v_R", "cmd_r", "v_P", "cmd_s", "observed", "ext",
    "k_reach", "k_keep", "v_avoid",
)

LEADER = """
automaton Leader {
  input event go : {mission, formation, finish};
  output event ext : {cmd_StartMission, cmd_StartFormation, cmd_EndFormation};
  mode L_idle { }
  mode L_mission { output { ext = cmd_StartMission; } }
  mode L_formation { output { ext = cmd_StartFormation; } }
  mode L_end { output { ext = cmd_EndFormation; } }
  initial L_idle { }
  edge L_idle -> L_mission on mission;
  edge L_mission -> L_formation on formation;
  edge L_formation -> L_end on finish;
}
"""


def follower_text(k: int) -> str:
    """The three follower automata with every shared name suffixed by ``_k``."""
    text = "\n".join((SPECS / name).read_text() for name in FOLLOWER_FILES)
    text = re.sub(r'^import "plant.hhv";\n', "", text, flags=re.M)
    pattern = re.compile(r"\b(" + "|".join(RENAMED) + r")\b")
    return 'import "plant.hhv";\n' + pattern.sub(lambda m: f"{m.group(1)}_{k}", text)


def write_specs(folder: Path, count: int) -> Path:
    shutil.copy(SPECS / "plant.hhv", folder / "plant.hhv")
    shutil.copy(SPECS / "plant.toml", folder / "plant.toml")
    imports, components, connections = [], ["Leader"], []
    for k in range(1, count + 1):
        (folder / f"follower_{k}.hhv").write_text(follower_text(k))
        imports.append(f'import "follower_{k}.hhv";')
        components += [f"FormationSupervisor_{k}", f"FormationPlanner_{k}", f"Regulation_{k}"]
        connections += [
            f"  connect Leader.ext -> FormationSupervisor_{k}.ext_{k};",
            f"  connect FormationPlanner_{k}.cmd_r_{k} -> Regulation_{k}.cmd_{k} "
            "{ cmd_p -> cmd_P; cmd_v -> cmd_V; }",
        ]
    main = folder / f"leader_{count}.hhv"
    main.write_text("\n".join(imports) + "\n" + LEADER + "\nsystem Team = "
                    + " || ".join(components) + " {\n" + "\n".join(connections) + "\n}\n")
    return main


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-k", type=int, default=8)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"{'k':>2s} {'components':>10s} {'full product':>14s} {'visited':>9s} "
          f"{'collapsed':>9s} {'edges':>8s} {'LPs':>5s} {'build (s)':>9s} {'modes/s':>9s} "
          f"{'collapse (s)':>12s}", flush=True)
    with tempfile.TemporaryDirectory() as scratch:
        for k in range(1, args.max_k + 1):
            main_file = write_specs(Path(scratch), k)
            build, collapse, product, collapsed = float("inf"), float("inf"), None, None
            for _ in range(args.repeat):
                # a fresh model each time: the collapse keeps its decisions per system
                system = load(main_file).system("Team")
                start = time.perf_counter()
                product = Composer(system, explain=False).build()
                build = min(build, time.perf_counter() - start)
                start = time.perf_counter()
                collapsed = product.collapsed()
                collapse = min(collapse, time.perf_counter() - start)
            print(f"{k:2d} {len(system.components):10d} {full_product_size(system):14.3g} "
                  f"{len(product.modes):9d} {len(collapsed.modes):9d} "
                  f"{len(collapsed.edges):8d} {product.lp_solved:5d} {build:9.3f} "
                  f"{len(product.modes) / build:9.0f} {collapse:12.3f}", flush=True)


if __name__ == "__main__":
    main()
