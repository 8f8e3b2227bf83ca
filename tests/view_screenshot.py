"""Run under xvfb-run by tests/test_view.py: starts `hdca view ARGS...`, waits for the line
that says the policy runs, lets the viewer draw for a few seconds, saves a screenshot of the
display to OUT and stops the viewer. Prints the viewer's output."""
import os
import select
import subprocess
import sys
import time

from PIL import ImageGrab

out, hdca, args = sys.argv[1], sys.argv[2], sys.argv[3:]
viewer = subprocess.Popen([hdca, "view", *args], stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True)
lines, deadline = [], time.monotonic() + 90
try:
    while time.monotonic() < deadline and viewer.poll() is None:
        ready, _, _ = select.select([viewer.stdout], [], [], 1.0)
        if ready:
            line = viewer.stdout.readline()
            lines.append(line.rstrip())
            if line.startswith("viewer: policy running"):
                time.sleep(4)          # the viewer draws frames with the policy running
                ImageGrab.grab(xdisplay=os.environ["DISPLAY"]).save(out)
                break
finally:
    alive = viewer.poll() is None
    viewer.terminate()
    try:
        viewer.wait(15)
    except subprocess.TimeoutExpired:
        viewer.kill()
print("\n".join(lines))
print(f"viewer alive when captured: {alive}")
