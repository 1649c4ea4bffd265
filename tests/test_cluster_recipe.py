"""The cluster recipe of docs/scale.md runs as written: its fenced bash blocks, read from the page
itself, start a Ray head and one worker node on this machine, and the recipe's check collects two
trials through them, the same two as the local backend.

How the page is read (its section "The paper scale on a cluster" says the same): every ```bash
block of that section, in order; the first line of each says where it runs (`# on the head node`
or `# on each worker node`). The only changes made to a block are the placeholders the text names:
HEAD -> 127.0.0.1, the port 6379 -> a free port, TOKEN -> what the head's `ray get-auth-token
--generate` printed. The blocks run up to the study's, which is not run (the paper scale does not
fit a test); it must join the cluster with the same options as the check.

Each node is a fresh HOME (where Ray keeps its token, ~/.ray/auth_token), both share a private
RAY_TMPDIR (Ray's sessions, sockets and logs) and the venv's PATH, and nothing of Ray's from this
process's environment (RAY_ADDRESS, RAY_AUTH_TOKEN) reaches them. The test ends the processes
its cluster started itself: each block runs in a process group of its own, which the Ray
processes it starts keep, and every one of them carries a marker in its environment. `ray stop`
is not used: it stops every Ray process of the machine by name, other tests' clusters too.
"""

import os
import re
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import pytest

pytest.importorskip("ray")
# torch and torchvision before the first camera render in this process (the local collection
# renders here): importing them after it crashed the process (training/scorer.py).
import training.scorer  # noqa: E402, F401, I001
from drake_grasp.cli import main  # noqa: E402
from studies.reproduction.digest import collection_digest  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "scale.md"
SECTION = "## The paper scale on a cluster"
NODES = {"# on the head node": "head", "# on each worker node": "worker"}
MARKER = "DRAKE_GRASP_TEST_RECIPE_CLUSTER"
RAY_OPTIONS = "--backend ray --ray-address HEAD:6379"  # how the check and the study join the cluster
BLOCK_TIMEOUT_S = 900  # the check under a full machine: a worker's start, its imports, two trials


def recipe_blocks(page: str) -> list:
    """(node, code) of every bash block of the cluster section, in order; code dedented."""
    section = page.split(SECTION, 1)[1].split("\n## ", 1)[0]
    blocks = []
    for indent, body in re.findall(r"^( *)```bash\n(.*?)^\1```", section, re.M | re.S):
        code = "\n".join(line[len(indent):] for line in body.splitlines())
        first = code.splitlines()[0].strip()
        assert first in NODES, f"docs/scale.md: a cluster block must start with one of {sorted(NODES)}, not {first!r}"
        blocks.append((NODES[first], code))
    return blocks


def placed(code: str, *, port: int, token: str = "") -> str:
    """The block with the text's placeholders filled in."""
    code = re.sub(r"\bHEAD\b", "127.0.0.1", code)
    code = re.sub(r"\b6379\b", str(port), code)
    return re.sub(r"\bTOKEN\b", token, code)


def test_the_page_is_read_as_the_recipe_it_shows():
    blocks = recipe_blocks(DOC.read_text())
    commands = [code.splitlines()[1] for _, code in blocks]
    assert [node for node, _ in blocks] == ["head", "head", "worker", "head", "head"]
    assert commands[0].startswith("ray get-auth-token --generate") and commands[1].startswith("ray start --head")
    assert "ray start --address HEAD:6379" in blocks[2][1] and "RAY_AUTH_TOKEN=TOKEN" in blocks[2][1]
    check, study = blocks[3][1], blocks[4][1]
    assert "drake-grasp collect" in check and "drake-grasp study" in study
    assert RAY_OPTIONS in check and RAY_OPTIONS in study
    assert placed("--address HEAD:6379 x6379 TOKENS", port=5, token="t") == "--address 127.0.0.1:5 x6379 TOKENS"


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class _Machine:
    """One machine playing the recipe's nodes: each a HOME; every block run in a process group of
    its own (the groups are remembered, to end what they started)."""

    def __init__(self, root: Path, work: Path):
        self.root, self.work, self.marker, self.groups = root, work, uuid.uuid4().hex, []
        (root / "ray").mkdir()
        for node in NODES.values():
            (root / node).mkdir()

    def env(self, node: str) -> dict:
        env = {key: value for key, value in os.environ.items() if not key.startswith("RAY_")}
        env.update(HOME=str(self.root / node), RAY_TMPDIR=str(self.root / "ray"),
                   PATH=os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")]),
                   **{MARKER: self.marker})
        return env

    def run(self, node: str, code: str) -> str:
        process = subprocess.Popen(["bash", "-euo", "pipefail", "-c", code], cwd=self.work, env=self.env(node),
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
        self.groups.append(process.pid)
        try:
            out, err = process.communicate(timeout=BLOCK_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            process.kill()
            out, err = process.communicate()
        assert process.returncode == 0, f"on the {node} node:\n{code}\nfailed ({process.returncode}):\n{out}\n{err}"
        return out

    def processes(self) -> list:
        """The PIDs this machine's blocks started that still run: in one of their process groups,
        or with the marker in their environment."""
        found = []
        for entry in Path("/proc").iterdir():
            if not entry.name.isdigit() or int(entry.name) == os.getpid():
                continue
            try:
                stat = (entry / "stat").read_text()
                group = int(stat[stat.rindex(")") + 2:].split()[2])
                marked = f"{MARKER}={self.marker}".encode() in (entry / "environ").read_bytes().split(b"\0")
            except (OSError, ValueError):
                continue  # gone meanwhile, or another user's
            if group in self.groups or marked:
                found.append(int(entry.name))
        return found

    def end(self) -> list:
        """Ends what the blocks started (SIGTERM, then SIGKILL after a grace); returns any left."""
        for sig, grace_s in ((signal.SIGTERM, 15.0), (signal.SIGKILL, 5.0)):
            for pid in self.processes():
                try:
                    os.kill(pid, sig)
                except OSError:
                    pass
            deadline = time.monotonic() + grace_s
            while self.processes() and time.monotonic() < deadline:
                time.sleep(0.5)
        return self.processes()


def _local_command(check: str, out: Path) -> list:
    """The check's `drake-grasp collect` on the local backend (one process) into `out`."""
    words = shlex.split(" ".join(line.split("#")[0] for line in check.replace("\\\n", " ").splitlines()))
    words = words[words.index("drake-grasp") + 1:]
    for option in ("--backend", "--ray-address", "--out"):
        at = words.index(option)
        del words[at:at + 2]
    return words + ["--out", str(out), "--workers", "1", "--no-progress"]


@pytest.mark.slow
def test_the_cluster_recipe_runs_as_written_and_collects_the_local_trials(tmp_path, monkeypatch):
    if not Path("/proc/self/stat").is_file():
        pytest.skip("ends its cluster's processes through /proc (Linux)")
    blocks = recipe_blocks(DOC.read_text())
    study = next(i for i, (_, code) in enumerate(blocks) if "drake-grasp study" in code)
    work = tmp_path / "checkout"  # the check runs in the project's checkout: its scenarios/ folder
    work.mkdir()
    (work / "scenarios").symlink_to(ROOT / "scenarios")
    # Short: Ray's socket paths under RAY_TMPDIR must fit a Unix socket's 107 bytes.
    root = Path(tempfile.mkdtemp(prefix="dg-recipe-", dir="/tmp"))
    machine, port, token = _Machine(root, work), _free_port(), ""
    try:
        for node, code in blocks[:study]:
            out = machine.run(node, placed(code, port=port, token=token))
            if "ray get-auth-token --generate" in code:
                token = out.strip()
                assert token and (root / "head" / ".ray" / "auth_token").read_text().strip() == token
    finally:
        left = machine.end()
        shutil.rmtree(root, ignore_errors=True)
    assert not left, f"processes of the recipe's cluster still run: {left}"
    check = next(code for _, code in blocks[:study] if "drake-grasp collect" in code)
    on_cluster = work / re.search(r"--out (\S+)", check).group(1)
    monkeypatch.chdir(work)
    assert main(_local_command(check, tmp_path / "local")) == 0
    assert collection_digest(on_cluster) == collection_digest(tmp_path / "local")
    assert len(list(on_cluster.glob("shard-*.h5"))) == 2
