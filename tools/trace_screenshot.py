"""Screenshot of a Rerun trace in Rerun's real web viewer, for the docs: serves the .rrd on
127.0.0.1 (`rerun --serve-web --bind 127.0.0.1`), opens it in headless Chromium (software WebGL)
and saves what the viewer shows after it has loaded.

    tools/venv.sh python tools/trace_screenshot.py TRACE.rrd --out docs/images/trace.png

Needs Chromium (`apt-get install chromium`); nothing else in modbot does.
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import websockets

WEB, GRPC, DEVTOOLS = 9090, 9876, 9222


def _wait_for(url: str, seconds: float) -> bytes:
    deadline = time.monotonic() + seconds
    while True:
        try:
            return urllib.request.urlopen(url, timeout=2).read()
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)


async def _capture(ws_url: str, page: str, wait_s: float, out: Path, size: tuple[int, int]):
    async with websockets.connect(ws_url, max_size=64 * 2**20) as ws:
        ids = iter(range(1, 1000))

        async def call(method: str, **params):
            i = next(ids)
            await ws.send(json.dumps({"id": i, "method": method, "params": params}))
            while True:
                reply = json.loads(await ws.recv())
                if reply.get("id") == i:
                    return reply.get("result", {})

        await call("Emulation.setDeviceMetricsOverride", width=size[0], height=size[1],
                   deviceScaleFactor=1, mobile=False)
        await call("Page.navigate", url=page)
        await asyncio.sleep(wait_s)  # the viewer is WebAssembly: it loads, then streams the data
        shot = await call("Page.captureScreenshot", format="png")
        out.write_bytes(base64.b64decode(shot["data"]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("trace", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--wait", type=float, default=45.0, help="seconds to let the viewer load")
    ap.add_argument("--size", type=int, nargs=2, default=(1800, 1100))
    args = ap.parse_args()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        print("trace_screenshot: needs Chromium (apt-get install chromium)", file=sys.stderr)
        return 2
    rerun = Path(sys.executable).with_name("rerun")
    # Own process groups: `rerun` is a launcher whose viewer process must end with it.
    viewer = subprocess.Popen([str(rerun), "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port",
                               str(WEB), "--port", str(GRPC), str(args.trace)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)
    profile = tempfile.mkdtemp()
    browser = subprocess.Popen([chromium, "--headless=new", "--no-sandbox", "--use-angle=swiftshader",
                                "--enable-unsafe-swiftshader", f"--user-data-dir={profile}",
                                f"--remote-debugging-port={DEVTOOLS}",
                                "--remote-debugging-address=127.0.0.1", "about:blank"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               start_new_session=True)
    try:
        _wait_for(f"http://127.0.0.1:{WEB}", 30)
        targets = json.loads(_wait_for(f"http://127.0.0.1:{DEVTOOLS}/json", 30))
        ws_url = next(t["webSocketDebuggerUrl"] for t in targets if t.get("type") == "page")
        page = (f"http://127.0.0.1:{WEB}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{GRPC}%2Fproxy")
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.out.with_name(args.out.stem + ".tmp.png")
        asyncio.run(_capture(ws_url, page, args.wait, tmp, tuple(args.size)))
        tmp.replace(args.out)
    finally:
        for proc in (browser, viewer):
            try:
                os.killpg(proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            proc.wait(timeout=10)
        shutil.rmtree(profile, ignore_errors=True)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
