"""Open a rerun web viewer URL in headless Chromium (Debian's, driven by Playwright) and report.

    python -m tests.helpers.viewer_probe URL --user-data-dir DIR [--seconds S] [--screenshot FILE.png]
                                         [--viewport WxH] [--connect-timeout S]

Watches for `--seconds` after the first data arrives, and on until the viewer's
own state holds some of it (bounded by `--connect-timeout` + `--seconds`).
Prints one JSON line: when the viewer opened its data stream (`ReadMessages`),
when the first data arrived, the bytes the viewer had read at each 5 s
checkpoint with the viewer's lag then, and whether the screenshot was taken.
The lag is read from the viewer itself: its page keeps the app's `WebHandle`
as `window._handle`, whose `viewer_state()` is the Viewer Control API's
encoded `GetStateResponse`; the newest wall-clock time in it (the monitor's
`time` timeline is wall clock) is the newest data the viewer has ingested,
so lag = now - that time.  The bytes are counted by
wrapping the page's `fetch` (the viewer reads its gRPC-web stream through it),
so they are what the viewer itself consumed, not merely what the socket got.
Runs as its own process so it can be started inside another network namespace.

The viewport is small by default (`--viewport`, 640x400): in software
rendering (SwiftShader, no GPU) Chromium's GPU process rasterises every frame
on the CPU, and that, not the data, bounds how fast the viewer ingests; at
1024x640 on 2 shared cores it fell behind by about 0.5 s per second where
640x400 caught up (the rig without cameras and arms).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from playwright.sync_api import TimeoutError as PlaywrightTimeout
from playwright.sync_api import sync_playwright

from cdf_cli.commands import wxh

CHROMIUM = "/usr/bin/chromium"
# As root in a container-like machine: no sandbox, no GPU (WebGL2 runs on SwiftShader), and no
# background connections to Google's services (refused here, and noise).
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--no-first-run", "--disable-quic", "--disable-default-apps"]

COUNT_STREAM = """
window.__cdf = {bytes: 0, first: null, last: null, streams: 0};
const cdfFetch = window.fetch.bind(window);
window.fetch = async (input, init) => {
  const resp = await cdfFetch(input, init);
  const url = typeof input === 'string' ? input : (input && input.url) || String(input);
  if (!url.includes('ReadMessages') || !resp.body) return resp;
  const s = window.__cdf;
  s.streams++;
  const counter = new TransformStream({transform(chunk, ctl) {
    s.bytes += chunk.byteLength; const t = Date.now(); if (s.first === null) s.first = t; s.last = t;
    ctl.enqueue(chunk);
  }});
  return new Response(resp.body.pipeThrough(counter), {status: resp.status, statusText: resp.statusText,
                                                        headers: resp.headers});
};
"""


STATE = "window._handle && window._handle.viewer_state ? Array.from(window._handle.viewer_state()) : null"


def _times_ns(buf: bytes, near_ns: int, depth: int = 0) -> list[int]:
    """Every protobuf varint / fixed64 in `buf` (walked generically, nested messages too) within a day of near_ns."""
    out: list[int] = []

    def varint(i: int) -> tuple[int, int]:
        v = shift = 0
        while i < len(buf):
            b = buf[i]
            i += 1
            v |= (b & 0x7F) << shift
            shift += 7
            if not b & 0x80:
                return v, i
        raise ValueError("truncated")

    i = 0
    try:
        while i < len(buf):
            key, i = varint(i)
            kind = key & 7
            if kind == 0:
                v, i = varint(i)
            elif kind == 1:
                v, i = int.from_bytes(buf[i:i + 8], "little", signed=True), i + 8
            elif kind == 5:
                i += 4
                continue
            elif kind == 2:
                n, i = varint(i)
                if depth < 10:
                    out += _times_ns(buf[i:i + n], near_ns, depth + 1)
                i += n
                continue
            else:
                break
            if abs(v - near_ns) < 86_400 * 10**9:
                out.append(v)
    except ValueError:
        pass
    return out


def viewer_lag_s(page) -> float | None:
    """now - the newest wall-clock time in the viewer's state (None before it has any)."""
    state = page.evaluate(STATE)
    now = time.time_ns()
    times = _times_ns(bytes(state), now) if state else []
    return round((now - max(times)) / 1e9, 2) if times else None


DEFAULT_VIEWPORT = (640, 400)


def probe(url: str, seconds: float, screenshot: str | None, user_data_dir: str,
          connect_timeout_s: float = 180.0, viewport: tuple[int, int] = DEFAULT_VIEWPORT) -> dict:
    """Load `url`; once data arrives watch `seconds` more, and on until the viewer holds some of it (all within
    connect_timeout_s + seconds); report."""
    report: dict = {"url": url, "checkpoints": []}
    start = time.time()

    def step(what: str) -> None:          # progress on stderr: where a hung probe is
        print(f"viewer_probe +{time.time() - start:.1f} s: {what}", file=sys.stderr, flush=True)

    step("starting playwright")
    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(user_data_dir, executable_path=CHROMIUM, headless=True,
                                                   args=FLAGS, viewport={"width": viewport[0], "height": viewport[1]})
        step("chromium launched")
        try:
            ctx.add_init_script(COUNT_STREAM)
            page = ctx.pages[0] if ctx.pages else ctx.new_page()
            t0 = time.time()
            page.goto(url, timeout=60_000)
            step("page loaded")
            watch_until = None
            while True:
                page.wait_for_timeout(5000)
                state = page.evaluate("window.__cdf") or {}
                now = time.time()
                report["checkpoints"].append({"t_s": round(now - t0, 1), "bytes": state.get("bytes", 0),
                                              "lag_s": viewer_lag_s(page)})
                report["streams"] = state.get("streams", 0)
                step(f"checkpoint {report['checkpoints'][-1]}")
                if state.get("first") is not None:
                    report["first_data_s"] = round(state["first"] / 1000 - t0, 1)
                    report["last_data_age_s"] = round(now - state["last"] / 1000, 1)
                    watch_until = watch_until or now + seconds        # from the first data on, watch `seconds`
                # done once `seconds` have passed since the first data and the viewer has ingested some (its
                # state holds a data time): bytes read are not yet data shown, and a page drawing in software
                # may take a minute to get there (or never, which the limit reports)
                ingested = any(c["lag_s"] is not None for c in report["checkpoints"])
                if (watch_until and now >= watch_until and ingested) or now - t0 > connect_timeout_s + seconds:
                    break
            if screenshot:
                step("screenshot")
                try:       # the viewer's canvas as drawn; a starved page may take long to draw one frame
                    page.screenshot(path=screenshot, timeout=60_000)
                    report["screenshot"] = screenshot
                except PlaywrightTimeout:
                    report["screenshot_timeout"] = True
        finally:
            step("closing chromium")
            ctx.close()
    step("done")
    return report


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("url")
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--screenshot", default=None)
    ap.add_argument("--user-data-dir", required=True)
    ap.add_argument("--viewport", type=_size, default=DEFAULT_VIEWPORT, help="WxH (default 640x400)")
    ap.add_argument("--connect-timeout", type=float, default=180.0, help="seconds to wait for the first data")
    args = ap.parse_args()
    print(json.dumps(probe(args.url, args.seconds, args.screenshot, args.user_data_dir, args.connect_timeout,
                           args.viewport)), flush=True)


def _size(text: str) -> tuple[int, int]:
    width, height = wxh(text)
    if width < 100 or height < 100:
        raise argparse.ArgumentTypeError(f"{text!r}: a viewer needs at least 100x100")
    return width, height


if __name__ == "__main__":
    main()
