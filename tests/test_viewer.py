"""Meshcat: the HTML recording, a real browser, and the live server on loopback."""

import base64
import json
import os
import re
import shutil
import signal
import subprocess
import tempfile
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from processes import alive, listening_sockets, wait_gone

import mobman_pin as mp

meshcat = pytest.importorskip("meshcat")
umsgpack = pytest.importorskip("umsgpack")

from mobman_pin.viewer import LiveViewer, MeshcatUnavailable, Scene, save_html  # noqa: E402


@pytest.fixture(scope="module")
def short_run(robot):
    from mobman_pin.scenario.experiment import run
    from mobman_pin.scenario.files import load_scenario, shipped_scenario

    scenario = load_scenario(
        shipped_scenario("paper_impact"), ["duration=4", "disturbance.instants=[1.0, 2.5]", "metrics_start=1"]
    )
    return run(scenario, robot)


def commands(path):
    text = Path(path).read_text()
    blobs = json.loads(re.search(r"var commands = (\[.*?\]);", text, re.S).group(1))
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def test_html_holds_one_track_per_moving_body(robot, short_run, tmp_path):
    path = save_html(robot, short_run, tmp_path / "run.html", fps=30)
    cmds = commands(path)
    animations = [c for c in cmds if c["type"] == "set_animation"]
    assert len(animations) == 1
    clips = {a["path"]: a["clip"] for a in animations[0]["animations"]}
    moving = {"base_link", "right_wheel", "left_wheel", "arm_link_1", "arm_link_2", "end_effector"}
    frames = int(round(4.0 * 30)) + 1
    for link in moving:
        clip = clips[f"/meshcat/robot/{link}"]
        names = sorted(track["name"] for track in clip["tracks"])
        assert names == [".position", ".quaternion"]
        assert all(len(track["keys"]) == frames for track in clip["tracks"])
    # the wheels turn: their quaternions change over the run
    wheel = {t["name"]: t for t in clips["/meshcat/robot/right_wheel"]["tracks"]}[".quaternion"]
    assert np.ptp([k["value"][1] for k in wheel["keys"]]) > 0.1
    assert path.stat().st_size < 5e6


def test_html_is_self_contained(robot, short_run, tmp_path):
    text = save_html(robot, short_run, tmp_path / "run.html").read_text()
    assert not re.search(r"<(script|link|img)[^>]+(src|href)\s*=", text)
    assert "fetch(" not in text.split("var viewer")[1]


def chromium():
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        if os.environ.get("CI") == "true":
            pytest.fail("chromium is required in CI (.ci/run installs it)")
        pytest.skip("chromium is not installed")
    return path


def screenshot(browser, page, out, budget_ms, netlog=None, attempts=2):
    """Headless Chromium screenshot; a browser that hangs on a loaded machine
    is started once more with a fresh profile before the test fails."""
    for attempt in range(attempts):
        with tempfile.TemporaryDirectory() as profile:
            cmd = [
                browser,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-background-networking",
                "--disable-component-update",
                "--no-first-run",
                f"--user-data-dir={profile}",
                "--window-size=900,650",
                f"--virtual-time-budget={budget_ms}",
                f"--screenshot={out}",
            ]
            if netlog:
                cmd.append(f"--log-net-log={netlog}")
            try:
                subprocess.run(
                    cmd + [Path(page).as_uri()],
                    check=True,
                    timeout=120,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
                return out
            except subprocess.TimeoutExpired:
                if attempt == attempts - 1:
                    raise
    return out


def load_png(path):
    import matplotlib.image

    return matplotlib.image.imread(path)[..., :3]


def page_requests(netlog: Path) -> list[str]:
    """URLs the page itself asked for (the browser's own background requests
    carry no origin and are left out), file: and data: excluded."""
    log = json.loads(netlog.read_text())
    start = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
    urls = []
    for event in log["events"]:
        params = event.get("params", {})
        if event["type"] == start and params.get("initiator") != "not an origin":
            url = params.get("url", "")
            if url and not url.startswith(("file:", "data:", "blob:")):
                urls.append(url)
    return urls


def test_recording_plays_in_a_real_browser(robot, short_run, tmp_path):
    browser = chromium()
    page = save_html(robot, short_run, tmp_path / "run.html")
    netlog = tmp_path / "net.json"
    early = load_png(screenshot(browser, page, tmp_path / "early.png", 500, netlog))
    late = load_png(screenshot(browser, page, tmp_path / "late.png", 3500))
    # the robot is drawn and framed: its saturated (orange/blue arm, red
    # trace) pixels cover thousands of pixels (a camera fitted to the whole
    # path, as before the view followed the robot, left about 600)
    for image in (early, late):
        saturation = image.max(axis=2) - image.min(axis=2)
        assert (saturation > 0.35).sum() > 1200, (saturation > 0.35).sum()
    # and it moves between the two moments
    assert (np.abs(early - late).max(axis=2) > 0.2).sum() > 50
    # no request left the page
    assert page_requests(netlog) == []


def test_the_request_check_sees_a_leaking_page(tmp_path):
    browser = chromium()
    leaking = tmp_path / "leak.html"
    leaking.write_text('<html><body><img src="http://127.0.0.1:9/pixel.png"></body></html>')
    netlog = tmp_path / "net.json"
    screenshot(browser, leaking, tmp_path / "leak.png", 300, netlog)
    assert page_requests(netlog) == ["http://127.0.0.1:9/pixel.png"]


def test_tiago_is_drawn_with_its_meshes(tiago):
    scene = Scene(tiago)
    kinds = {
        c.object.geometry.__class__.__name__
        for c in scene.commands
        if c.__class__.__name__ == "SetObject" and hasattr(c.object, "geometry")
    }
    assert "MeshGeometry" in kinds and "base_link" in scene.links  # STL/DAE meshes


def test_live_server_listens_on_loopback_only(robot, short_run):
    """Every socket the server's process tree listens on is 127.0.0.1: the
    ZMQ socket and the web server (Meshcat's own would take every interface)."""
    with LiveViewer(timeout=20) as live:
        sockets = listening_sockets(os.getpid())
        ports = {port for _, port, _ in sockets}
        web_port = int(live.web_url.rsplit(":", 1)[1].split("/")[0])
        zmq_port = int(live.zmq_url.rsplit(":", 1)[1])
        assert {web_port, zmq_port} <= ports, sockets
        assert all(address == "127.0.0.1" for address, _, _ in sockets), sockets
        assert live.web_url.startswith("http://127.0.0.1:")
        live.send_scene(Scene(robot, short_run))
        with urllib.request.urlopen(live.web_url, timeout=10) as response:
            assert response.status == 200 and b"MeshCat" in response.read()
    assert live.process.poll() is not None


def test_live_page_shows_the_robot_in_a_real_browser(robot, short_run, tmp_path):
    browser = chromium()
    with LiveViewer(timeout=20) as live:
        live.send_scene(Scene(robot, short_run))
        with tempfile.TemporaryDirectory() as profile:
            subprocess.run(
                [
                    browser,
                    "--headless",
                    "--no-sandbox",
                    "--disable-gpu",
                    "--disable-background-networking",
                    "--disable-component-update",
                    "--no-first-run",
                    f"--user-data-dir={profile}",
                    "--window-size=900,650",
                    "--virtual-time-budget=3000",
                    f"--screenshot={tmp_path / 'live.png'}",
                    live.web_url,
                ],
                check=True,
                timeout=120,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
    image = load_png(tmp_path / "live.png")
    assert ((image.max(axis=2) - image.min(axis=2)) > 0.35).sum() > 50  # the robot's colours arrived over the websocket


def test_port_taken_is_a_clear_error():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(MeshcatUnavailable, match=f"port {port} is already in use"):
            LiveViewer(port=port)


def test_missing_meshcat_names_the_install(robot, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def fake_import(name, *args, **kwargs):
        if name.startswith("meshcat"):
            raise ImportError("No module named 'meshcat'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    with pytest.raises(MeshcatUnavailable, match=r"pip install 'mobman_pin\[viz\]'"):
        Scene(robot)


def test_bad_fps(robot):
    with pytest.raises(mp.MobmanError, match="fps"):
        Scene(robot, fps=0)


def start_animate(tmp_path):
    """``mobman animate`` serving a 1 s run live; returns (process, server pid)."""
    import sys

    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mobman_pin",
            "animate",
            "--scenario",
            "paper_impact",
            "--set",
            "duration=1",
            "--set",
            "metrics_start=0.5",
            "--quiet",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    line = proc.stdout.readline()  # printed once the scene is on the server
    servers = [p for p in process_tree_of(proc.pid) if p != proc.pid]
    if "Meshcat: open http://127.0.0.1:" not in line or len(servers) != 1:
        for pid in [proc.pid, *servers]:
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
        pytest.fail(f"mobman animate did not serve: {line!r}")
    return proc, servers[0]


def process_tree_of(pid):
    from processes import process_tree

    return process_tree(pid)


@pytest.fixture
def animate(tmp_path):
    """A live ``mobman animate`` and its server; both stopped by id whatever the test does."""
    proc, server = start_animate(tmp_path)
    yield proc, server
    for pid in (proc.pid, server):
        if alive(pid):
            os.kill(pid, signal.SIGKILL)
    proc.communicate(timeout=30)


def test_sigterm_stops_animate_and_its_server(animate):
    proc, server = animate
    assert all(address == "127.0.0.1" for address, _, _ in listening_sockets(proc.pid))
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=30)
    assert proc.returncode == 143
    assert wait_gone(server, 10), "the Meshcat server outlived mobman animate"


def test_the_server_ends_when_its_parent_is_killed(animate):
    proc, server = animate
    proc.kill()
    proc.wait(timeout=30)
    assert wait_gone(server, 10), "the Meshcat server outlived a killed parent"
    assert not alive(server)


def test_bad_ports_are_refused_by_the_cli(capsys):
    from mobman_pin.cli import main

    for port in ("0", "70000", "-1", "http"):
        with pytest.raises(SystemExit) as info:
            main(["animate", "--port", port])
        assert info.value.code == 2
        assert "is not a port number" in capsys.readouterr().err


#: Markup that runs a script wherever it is put into a page unescaped.
MARKUP = "x</title><script>document.title='PWNED'</script><title>"
#: Markup that runs a script wherever it is put into the DOM as HTML.
LINK_MARKUP = "arm<img src=x onerror=\"document.title='PWNED'\">"


@pytest.fixture(scope="module")
def marked_robot(tmp_path_factory):
    """The paper robot named with markup, one of its links too."""
    from xml.sax.saxutils import quoteattr

    text = mp.paper_robot_urdf().read_text()
    text = text.replace('<robot name="mobile_manipulator"', f"<robot name={quoteattr(MARKUP)}")
    text = text.replace('"arm_link_2"', quoteattr(LINK_MARKUP))
    path = tmp_path_factory.mktemp("marked") / "robot.urdf"
    path.write_text(text)
    robot = mp.MobileManipulator.from_urdf(path)
    assert robot.model.name == MARKUP and robot.model.existFrame(LINK_MARKUP)
    return robot


def test_markup_in_a_name_is_text_in_the_page(marked_robot):
    from mobman_pin.viewer import html_page

    page = html_page(Scene(marked_robot), title=MARKUP)
    head = page[: page.index("<script>")]
    assert (
        "<title>x&lt;/title&gt;&lt;script&gt;document.title=&#x27;PWNED&#x27;&lt;/script&gt;&lt;title&gt;</title>"
        in head
    )
    assert page.count("<title>") == 1 and page.count("</script>") == 2  # only the page's own two scripts


def test_values_in_a_script_cannot_end_it():
    from mobman_pin.viewer.recording import script_json

    value = ["</script><script>alert(1)</script>", "<!--", "a & b", "line\u2028break\u2029", "é"]
    text = script_json(value)
    assert not set(text) & set("<>&\u2028\u2029") and text.isascii()
    assert json.loads(text) == value


def test_markup_in_names_does_not_run_in_a_real_browser(marked_robot, tmp_path):
    browser = chromium()
    page = save_html(marked_robot, _rest_run(marked_robot), tmp_path / "marked.html")
    with tempfile.TemporaryDirectory() as profile:
        dom = subprocess.run(
            [
                browser,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-background-networking",
                "--disable-component-update",
                "--no-first-run",
                f"--user-data-dir={profile}",
                "--virtual-time-budget=2000",
                "--dump-dom",
                page.as_uri(),
            ],
            check=True,
            timeout=120,
            capture_output=True,
            text=True,
        ).stdout
    title = re.search(r"<title>(.*?)</title>", dom, re.S).group(1)
    assert title == "mobman_pin: x&lt;/title&gt;&lt;script&gt;document.title='PWNED'&lt;/script&gt;&lt;title&gt;", title
    # Meshcat's controls list the link by name, as text: no element was made of it
    assert "<img" not in dom and "arm&lt;img src=x onerror=\"document.title='PWNED'\"&gt;" in dom


def _rest_run(robot):
    """A 1 s result of the robot at rest."""
    from mobman_pin.results.result import SimulationResult

    n, k = 31, robot.k
    q = robot.configuration(*mp.model.paper.INITIAL_BASE, [*mp.model.paper.INITIAL_WHEELS, *mp.model.paper.INITIAL_ARM])
    zeros = np.zeros((n, k))
    return SimulationResult(
        t=np.linspace(0.0, 1.0, n),
        q=np.tile(q, (n, 1)),
        eta=zeros,
        tau=zeros,
        d=zeros,
        d_hat=zeros,
        y=np.zeros((n, 4)),
        y_des=np.zeros((n, 4)),
        ee=np.zeros((n, 3)),
        ee_des=np.zeros((n, 3)),
    )


@pytest.fixture
def live_server():
    """A live viewer's server, stopped by its pid whatever the test does."""
    live = LiveViewer(timeout=20)
    yield live, int(live.web_url.rsplit(":", 1)[1].split("/")[0])
    live.close()
    if alive(live.process.pid):
        os.kill(live.process.pid, signal.SIGKILL)
    assert wait_gone(live.process.pid, 10)


def http_status(port, host, path="/static/", headers=()):
    """The status code the server on 127.0.0.1:port answers a GET with this Host header."""
    import socket

    lines = [f"GET {path} HTTP/1.1", f"Host: {host}", "Connection: close", *headers, "", ""]
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall("\r\n".join(lines).encode("ascii"))
        return int(s.recv(64).split(b" ", 2)[1])


WEBSOCKET = (
    "Upgrade: websocket",
    "Connection: Upgrade",
    "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==",
    "Sec-WebSocket-Version: 13",
)


def test_the_live_server_answers_loopback_hosts_only(live_server):
    """A page on another site that rebinds its name to 127.0.0.1 sends its
    own Host: refused, for the viewer's files and its websocket."""
    live, port = live_server
    for host in (f"127.0.0.1:{port}", f"localhost:{port}", f"LOCALHOST:{port}", f"[::1]:{port}"):
        assert http_status(port, host) == 200, host
    for host in (
        f"evil.example:{port}",
        "evil.example",
        f"127.0.0.1:{port + 1}",
        "127.0.0.1",
        f"127.0.0.1.evil:{port}",
        f"localhost.evil.example:{port}",
        f"[::2]:{port}",
        "",
    ):
        assert http_status(port, host) == 403, host
        assert http_status(port, host, "/static/main.min.js") == 403, host
        origin = (f"Origin: http://{host}",)
        assert http_status(port, host, "/", WEBSOCKET + origin) == 403, host
    assert http_status(port, f"127.0.0.1:{port}", "/", WEBSOCKET + (f"Origin: http://127.0.0.1:{port}",)) == 101


def test_host_rule():
    from mobman_pin.viewer._server import host_allowed

    assert host_allowed("127.0.0.1:7000", 7000) and host_allowed("[::1]:7000", 7000)
    assert host_allowed("localhost", 80) and not host_allowed("localhost", 7000)
    assert not host_allowed("127.0.0.1:7000:7000", 7000) and not host_allowed("127.0.0.1:07000x", 7000)


def test_tiago_without_its_mesh_files_is_drawn_from_the_rest(tiago, tmp_path, monkeypatch):
    """example-robot-data 6.x ships TIAGo's URDF without its meshes: every
    mesh is listed as not drawn, the links are still animated."""
    from mobman_pin.viewer import scene as scene_module

    share = tmp_path / "share" / "example-robot-data" / "robots"
    share.mkdir(parents=True)
    monkeypatch.setattr(scene_module, "example_robot_data_dir", lambda: share)
    monkeypatch.setenv("MOBMAN_PIN_ROOTS", str(tmp_path / "share"))  # that share folder, as a known root
    scene = Scene(tiago)
    meshes = {
        v.geometry.mesh.filename
        for link in tiago.source.yourdfpy().robot.links
        for v in link.visuals
        if v.geometry.mesh is not None
    }
    assert len(meshes) > 10 and sorted(scene.undrawn) == sorted((name, "no such file") for name in meshes)
    assert {"base_link", "arm_1_link", "arm_4_link"} <= set(scene.links)
    kinds = {
        c.object.geometry.__class__.__name__
        for c in scene.commands
        if c.__class__.__name__ == "SetObject" and hasattr(c.object, "geometry")
    }
    assert "MeshGeometry" not in kinds and kinds  # its boxes and cylinders are drawn


def test_the_size_estimate_is_the_page_written(robot, tmp_path):
    """The estimate a recording is refused by is the size of the page it
    would write (Meshcat's script apart), to 15 %."""
    import meshcat as mc_package

    from mobman_pin.viewer.scene import recording_size

    run = _rest_run(robot)
    run.t[:] = np.linspace(0.0, 60.0, len(run.t))
    scene = Scene(robot, run)
    page = save_html(robot, run, tmp_path / "long.html").stat().st_size
    script = (Path(mc_package.__file__).parent / "viewer" / "dist" / "main.min.js").stat().st_size
    _, estimate = recording_size(60.0, 30.0, scene.moving_nodes, len(run.t), 0)
    assert abs(estimate - (page - script)) < 0.15 * (page - script), (estimate, page - script)


def test_the_fps_a_refusal_suggests_fits(robot):
    from mobman_pin.viewer.scene import check_recording_size

    with pytest.raises(mp.MobmanError, match=r"at most (\d+) fits") as info:
        check_recording_size(3600.0, 30.0, 9, 2, 0)
    fits = int(re.search(r"at most (\d+) fits", str(info.value)).group(1))
    check_recording_size(3600.0, fits, 9, 2, 0)
    with pytest.raises(mp.MobmanError):
        check_recording_size(3600.0, fits + 1, 9, 2, 0)


def test_each_keyframe_shows_the_nearest_sample_of_an_uneven_run(robot, tmp_path):
    """Samples at t = 0, 0.1, 1 s: the keyframe at 0.5 s shows the sample at
    0.1 s (the nearest), not the one a uniform period of 0.1 s would pick."""
    run = _rest_run(robot)
    keep = [0, 3, 30]
    run = type(run)(
        **{
            name: getattr(run, name)[keep]
            for name in ("t", "q", "eta", "tau", "d", "d_hat", "y", "y_des", "ee", "ee_des")
        }
    )
    run.q[:, 0] = [0.0, 1.0, 2.0]  # the platform's x at each sample
    clip = {
        a["path"]: a["clip"]
        for c in commands(save_html(robot, run, tmp_path / "uneven.html"))
        if c["type"] == "set_animation"
        for a in c["animations"]
    }["/meshcat/robot/base_link"]
    position = {k["time"]: k["value"][0] for t in clip["tracks"] if t["name"] == ".position" for k in t["keys"]}
    assert [position[n] for n in (0, 1, 2, 15, 16, 17, 30)] == [0.0, 0.0, 1.0, 1.0, 1.0, 2.0, 2.0]


def test_a_web_port_of_6000_is_not_taken_by_the_servers_own_zmq_socket():
    """Meshcat's ZMQ socket searched from port 6000 and took a web --port of
    6000 first ('Address already in use' though nothing else listened)."""
    import socket

    with socket.socket() as probe:
        try:
            probe.bind(("127.0.0.1", 6000))
        except OSError:
            pytest.skip("port 6000 is in use on this machine")
    live = LiveViewer(port=6000, timeout=20)
    try:
        assert live.web_url.startswith("http://127.0.0.1:6000/") and not live.zmq_url.endswith(":6000")
        assert http_status(6000, "127.0.0.1:6000") == 200
    finally:
        live.close()
        if alive(live.process.pid):
            os.kill(live.process.pid, signal.SIGKILL)
        assert wait_gone(live.process.pid, 10)


def test_recording_shows_the_time_and_a_legend(robot, short_run, tmp_path):
    import html

    from mobman_pin.viewer.recording import LEGEND, html_page

    page = html_page(Scene(robot, short_run))
    assert f'<div id="clock">t = {short_run.t[0]:.2f} s</div>' in page
    assert all(html.escape(text) in page for _, text in LEGEND) and "viewer.animator.time * speed" in page
    assert 'id="clock"' not in html_page(Scene(robot))  # no run, no clock


def test_the_ground_grid_has_lines_in_both_directions(robot, short_run):
    scene = Scene(robot, short_run)
    (grid,) = [c for c in scene.commands if hasattr(c, "object") and c.path.lower() == "/meshcat/ground_grid"]
    ends = grid.object.geometry.position.T.reshape(-1, 2, 3)  # one segment per pair of points
    along_x = np.isclose(ends[:, 0, 1], ends[:, 1, 1]).sum()
    along_y = np.isclose(ends[:, 0, 0], ends[:, 1, 0]).sum()
    assert along_x > 3 and along_y > 3 and along_x + along_y == len(ends)
    low, high = short_run.q[:, :2].min(axis=0), short_run.q[:, :2].max(axis=0)
    assert (ends[:, :, :2].min(axis=(0, 1)) <= low - 1.5).all() and (
        ends[:, :, :2].max(axis=(0, 1)) >= high + 1.5
    ).all()
