"""`hhv compose`: valid DOT, the JSON contract of docs/cli.md, --explain, --no-prune."""

import json
import shutil
import subprocess
import sys

import pydot
import pytest


def run(*args):
    return subprocess.run([sys.executable, "-m", "hhv", "compose", *map(str, args)],
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("name, system, modes", [("formation.hhv", "Formation", 6),
                                                 ("mission.hhv", "Mission", 10)])
def test_dot_parses_and_renders(specs_dir, tmp_path, name, system, modes):
    out = run(specs_dir / name)
    assert out.returncode == 0, out.stderr
    graph, = pydot.graph_from_dot_data(out.stdout)
    assert graph.get_name().strip('"') == system
    nodes = [n for n in graph.get_nodes() if n.get_name().startswith("m")]
    assert len(nodes) == modes
    if shutil.which("dot"):
        svg = subprocess.run(["dot", "-Tsvg"], input=out.stdout, capture_output=True,
                             text=True, timeout=60)
        assert svg.returncode == 0 and "<svg" in svg.stdout, svg.stderr


def test_json_shape(specs_dir):
    out = run(specs_dir / "formation.hhv", "--format", "json")
    data = json.loads(out.stdout)
    assert {"system", "components", "modes", "edges", "pruned", "full_product_modes",
            "time_s"} <= set(data)
    assert data["components"] == ["FormationSupervisor", "FormationPlanner", "Regulation"]
    for mode in data["modes"]:
        assert {"id", "components", "initial"} <= set(mode)
        assert set(mode["components"]) == set(data["components"])
    ids = {m["id"] for m in data["modes"]}
    for edge in data["edges"]:
        assert {"source", "target", "events", "guard"} <= set(edge)
        assert edge["source"] in ids and edge["target"] in ids
    assert {"modes", "edges", "reasons"} <= set(data["pruned"])
    assert len(data["pruned"]["reasons"]) == data["pruned"]["modes"] + data["pruned"]["edges"]
    assert data["full_product_modes"] == 90
    assert data["dead_ends"] == []      # every run of the case study reaches a stable mode
    assert sum(m["initial"] for m in data["modes"]) == 1


def test_explain_gives_one_reason_per_dropped_item(specs_dir):
    out = run(specs_dir / "formation.hhv", "--explain")
    lines = [line for line in out.stderr.splitlines() if line.startswith("dropped ")]
    summary = out.stderr.splitlines()[-1]
    assert "6 modes and 9 edges kept" in summary
    modes, edges = (int(summary.split("; ")[1].split()[k]) for k in (0, 3))
    assert len(lines) == modes + edges == len(set(lines))
    assert any("transient" in line and "Hover_p, pc" in line for line in lines)


def test_no_prune_builds_the_full_product(specs_dir):
    out = run(specs_dir / "formation.hhv", "--no-prune", "--format", "json")
    data = json.loads(out.stdout)
    assert len(data["modes"]) == data["full_product_modes"] == 90
    assert data["pruned"]["modes"] == 0 and data["pruned"]["reasons"] == []


def test_keep_transient_shows_zero_duration_modes(specs_dir):
    data = json.loads(run(specs_dir / "formation.hhv", "--keep-transient",
                          "--format", "json").stdout)
    assert sum(m["transient"] for m in data["modes"]) == 12
    out = run(specs_dir / "formation.hhv", "--keep-transient")
    assert "dashed" in out.stdout


def test_output_file_and_bad_system(specs_dir, tmp_path):
    target = tmp_path / "f.dot"
    out = run(specs_dir / "formation.hhv", "-o", target)
    assert out.returncode == 0 and out.stdout == "" and target.read_text().startswith("digraph")
    out = run(specs_dir / "formation.hhv", "--system", "Nope", "-o", tmp_path / "g.dot")
    assert out.returncode == 2 and "no system 'Nope'" in out.stderr
    assert not (tmp_path / "g.dot").exists() and "Traceback" not in out.stderr
    out = run(specs_dir / "regulation.hhv")
    assert out.returncode == 2 and "declares no system" in out.stderr
