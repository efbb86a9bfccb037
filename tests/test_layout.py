"""The architecture as the import graph shows it: no cycles, no upward imports, and a robot
agent's process that reaches neither torch nor the vision side."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


def import_graph() -> dict[str, set[str]]:
    """Module -> the hsi modules it imports anywhere in its body (also inside functions)."""
    modules = {}
    for path in (ROOT / "hsi").rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    graph = {m: set() for m in modules}
    for name, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").startswith("hsi"):
                targets = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            graph[name] |= {t for t in targets if t in modules and t != name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_the_graph_sees_imports_inside_functions():
    graph = import_graph()
    assert "hsi.vision.classifier" in graph["hsi.vision.eyes"]  # imported lazily, inside make_eyes
    assert "hsi.nodes.run" in graph["hsi.cli"]


def test_no_import_cycles():
    assert cycles(import_graph()) == []


def test_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


# layer -> what it must never import (prefixes)
FORBIDDEN = {
    "hsi.messages": ["hsi.config", "hsi.transport", "hsi.swarm", "hsi.vision", "hsi.world", "hsi.operator", "hsi.nodes"],
    "hsi.config": ["hsi.transport", "hsi.swarm", "hsi.vision", "hsi.world", "hsi.operator", "hsi.tracker", "hsi.nodes"],
    "hsi.transport": ["hsi.security", "hsi.swarm", "hsi.vision", "hsi.world", "hsi.operator", "hsi.tracker", "hsi.nodes",
                      "hsi.console", "hsi.sources", "hsi.cli"],
    # the secure profile sits on the transport: keys, access control, TLS configs, the secure hub
    "hsi.security": ["hsi.swarm", "hsi.vision", "hsi.world", "hsi.operator", "hsi.tracker", "hsi.console", "hsi.sources",
                     "hsi.nodes", "hsi.cli"],
    "hsi.swarm": ["hsi.vision", "hsi.world", "hsi.operator", "hsi.tracker", "hsi.sources", "hsi.nodes", "hsi.cli"],
    "hsi.vision": ["hsi.swarm", "hsi.world", "hsi.operator", "hsi.tracker", "hsi.transport", "hsi.nodes"],
    "hsi.world": ["hsi.swarm", "hsi.vision", "hsi.operator", "hsi.tracker", "hsi.nodes", "hsi.cli"],
    "hsi.tracker": ["hsi.swarm", "hsi.vision", "hsi.world", "hsi.operator", "hsi.nodes", "hsi.cli"],
    "hsi.operator": ["hsi.world", "hsi.tracker", "hsi.nodes", "hsi.cli"],
    "hsi.sources": ["hsi.swarm", "hsi.vision", "hsi.world", "hsi.operator", "hsi.tracker", "hsi.transport", "hsi.nodes"],
    "hsi.console": ["hsi.swarm", "hsi.vision", "hsi.world", "hsi.operator", "hsi.tracker", "hsi.security", "hsi.nodes",
                    "hsi.cli"],
    "hsi.nodes": ["hsi.cli"],
    # the run's report: messages in, figures out, for the nodes and the console alike
    "hsi.report": ["hsi.swarm", "hsi.vision", "hsi.world", "hsi.operator", "hsi.tracker", "hsi.security", "hsi.nodes",
                   "hsi.console", "hsi.cli"],
}
# exceptions, by name: the gesture log is pure (messages in, messages out) and is the one place
# that de-duplicates gesture events, for the agents, the operator, the console and its recordings;
# the override log likewise, the e-stops and Resumes a console serves and a restarted robot replays;
# the swarm metrics are pure (poses and states in, numbers out; numpy and hsi.lattice only), one
# definition for the run's summary and the recording's (``hsi replay``); the run's report folds
# them, with the robots' sequence digest (one definition: `hsi.swarm.consensus.digest`); the judge
# of the goal, which runs the swarm's own plan (`hsi.swarm.goal`), is handed to it by the nodes
ALLOWED = {"hsi.console": ["hsi.swarm.gesture_log", "hsi.swarm.override_log", "hsi.world.metrics"],
           "hsi.report": ["hsi.swarm.gesture_log", "hsi.swarm.consensus", "hsi.world.metrics"]}


def upward_imports(graph: dict[str, set[str]], layer: str) -> list[str]:
    return [f"{m} -> {d}" for m, deps in graph.items() if m == layer or m.startswith(layer + ".")
            for d in deps for f in FORBIDDEN[layer] if (d == f or d.startswith(f + ".")) and d not in ALLOWED.get(layer, ())]


@pytest.mark.parametrize("layer", FORBIDDEN)
def test_no_upward_imports(layer):
    assert upward_imports(import_graph(), layer) == []


def test_the_layer_rules_see_an_upward_import():
    """The imports this suite once let through (transport -> security, sources -> vision), put
    back into the graph: each is found; the named exception is not."""
    graph = import_graph()
    graph["hsi.transport.session"] = graph["hsi.transport.session"] | {"hsi.security.session"}
    graph["hsi.sources"] = graph["hsi.sources"] | {"hsi.vision.render"}
    assert upward_imports(graph, "hsi.transport") == ["hsi.transport.session -> hsi.security.session"]
    assert upward_imports(graph, "hsi.sources") == ["hsi.sources -> hsi.vision.render"]
    assert "hsi.swarm.gesture_log" in graph["hsi.console.state"] and upward_imports(graph, "hsi.console") == []


def test_run_time_vision_never_reaches_training_code():
    graph = import_graph()
    training = {m for m in graph if m.startswith("hsi.vision.training")}
    assert training, "no training modules found: the check below would pass for nothing"
    run_time = ("hsi.vision.classifier", "hsi.vision.eyes", "hsi.vision.filter", "hsi.vision.preprocess", "hsi.sources")
    missing = [m for m in run_time if m not in graph]
    assert missing == [], f"moved or renamed: {missing} (update this list)"
    for m in run_time:  # not only direct imports: nothing a run-time module reaches, however far
        reached, todo = set(), [m]
        while todo:
            for d in graph[todo.pop()] - reached:
                reached.add(d)
                todo.append(d)
        assert not reached & training, (m, sorted(reached & training))


def modules_loaded(code: str, timeout_s: float = 120) -> set[str]:
    """The modules a fresh interpreter has loaded after running ``code``, which ends by printing
    ``sys.modules``' names (what a process of ours would load, without this test's imports)."""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout_s, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    return set(p.stdout.split())


def test_a_robot_agent_imports_neither_torch_nor_vision():
    """What ``hsi robot`` imports, in a fresh interpreter: the CLI, the robot's node, its config."""
    code = (
        "import sys\n"
        "import hsi.cli, hsi.nodes.robot, hsi.transport.zenoh_bus\n"
        "from hsi.config import load_agent_params, load_world\n"
        "load_agent_params(load_world('testbed3'), 0)\n"
        "print(' '.join(sorted(sys.modules)))\n"
    )
    loaded = modules_loaded(code)
    assert "hsi.nodes.robot" in loaded and "hsi.swarm.agent" in loaded
    assert not {"torch", "cv2", "pymunk"} & loaded
    # the vision package is only where its CLI commands are registered
    assert {m for m in loaded if m.startswith("hsi.vision")} <= {"hsi.vision", "hsi.vision.cli"}
    assert not {m for m in loaded if m.startswith(("hsi.world", "hsi.tracker", "hsi.sources", "hsi.nodes.run"))}


def test_an_onboard_robot_imports_no_torch():
    """What ``hsi robot --perception onboard`` loads to see and agree: the ONNX classifier, its
    eyes, the agreement; one frame through them. No torch, no simulator."""
    code = (
        "import sys\n"
        "import numpy as np\n"
        "import hsi.cli, hsi.nodes.robot\n"
        "from hsi.config import load_agent_params, load_world, with_perception\n"
        "from hsi.nodes.onboard import robot_eyes, run_eyes\n"
        "from hsi.swarm.onboard import Agreement\n"
        "p = load_agent_params(with_perception(load_world('testbed3'), 'onboard'), 0)\n"
        "eyes = robot_eyes(15)\n"
        "eyes.see_frame(np.zeros((120, 160), np.uint8), 0.0)\n"
        "Agreement(0, p.count, p.perception).observe('Fist', 0.0, 1.0, 0.0)\n"
        "print(' '.join(sorted(sys.modules)))\n"
    )
    loaded = modules_loaded(code)
    assert {"onnxruntime", "hsi.vision.onnx_classifier", "hsi.swarm.consensus"} <= loaded
    assert not {"torch", "pymunk"} & loaded
    assert not {m for m in loaded if m.startswith(("hsi.world", "hsi.tracker", "hsi.nodes.run", "hsi.vision.training"))}


def test_hand_landmarks_import_neither_torch_nor_tensorflow():
    """What a robot's process loads to find hand landmarks: the package, the shipped models, one
    frame through them (detector, landmark model, tracking). onnxruntime only: no torch, no
    tensorflow, no mediapipe (the models' conversion tools stay in their own environment)."""
    code = (
        "import sys\n"
        "import numpy as np\n"
        "from hsi.vision.landmarks import load_landmarker\n"
        "lm = load_landmarker(threads=1, tracking=True)\n"
        "lm.find(np.zeros((480, 640, 3), np.uint8))\n"
        "assert lm.stats.detector_runs >= 1\n"
        "print(' '.join(sorted(sys.modules)))\n"
    )
    loaded = modules_loaded(code)
    assert {"onnxruntime", "hsi.vision.landmarks.landmarker", "hsi.vision.landmarks.palm"} <= loaded
    heavy = {"torch", "tensorflow", "tf2onnx", "ai_edge_litert", "mediapipe", "jax"}
    assert not {m.split(".")[0] for m in loaded} & heavy
    assert not {m for m in loaded if m.startswith(("hsi.vision.training", "hsi.vision.classifier", "hsi.world"))}


def test_a_robot_on_landmarks_imports_no_torch():
    """What ``hsi robot --perception onboard --recognizer landmarks`` loads to see: the palm
    detector and the landmark model on onnxruntime, the landmark classifier in numpy, the eyes;
    one colour frame through them. No torch, no simulator, no training code."""
    code = (
        "import sys\n"
        "import numpy as np\n"
        "import hsi.cli, hsi.nodes.robot\n"
        "from hsi.config import Recognizer\n"
        "from hsi.nodes.onboard import robot_eyes, run_eyes\n"
        "eyes = robot_eyes(15, recognizer=Recognizer.LANDMARKS)\n"
        "eyes.see_frame(np.full((480, 640, 3), (30, 80, 150), np.uint8), 0.0)\n"
        "assert eyes.view(0.0, None).recognizer == 'landmarks'\n"
        "print(' '.join(sorted(sys.modules)))\n"
    )
    loaded = modules_loaded(code)
    assert {"onnxruntime", "hsi.vision.landmarks.landmarker", "hsi.vision.landmarks.recognizer"} <= loaded
    assert not {"torch", "pymunk"} & loaded
    assert not {m for m in loaded if m.startswith(("hsi.world", "hsi.tracker", "hsi.nodes.run", "hsi.vision.training"))}
