"""Which operations can run inside a wp.capture_if body of a CUDA graph (Warp 1.19)?"""
import sys
import warp as wp
wp.config.quiet = True
wp.init()
d = "cuda:0"
n = 100000

@wp.kernel
def touch(a: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    a[i] = a[i] + wp.vec3(1e-6)

@wp.kernel
def copy_vec3(src: wp.array(dtype=wp.vec3), dst: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    dst[i] = src[i]

pts = wp.array(__import__("numpy").random.rand(n, 3).astype("float32"), dtype=wp.vec3, device=d)
other = wp.zeros_like(pts)
flag = wp.ones(1, dtype=wp.int32, device=d)
grid = wp.HashGrid(64, 64, 64, device=d)
grid.reserve(n)
grid.build(pts, 0.02)
wp.synchronize()

def body_kernel():
    wp.launch(touch, n, [pts], device=d)
def body_copy():
    wp.copy(other, pts)
def body_copy_kernel():
    wp.launch(copy_vec3, n, [pts, other], device=d)
def body_grid():
    grid.build(pts, 0.02)

for name, body in [("kernel", body_kernel), ("copy_kernel", body_copy_kernel), ("wp.copy", body_copy), ("grid.build", body_grid)]:
    try:
        with wp.ScopedCapture(device=d) as cap:
            wp.capture_if(flag, on_true=body)
        wp.capture_launch(cap.graph)
        wp.synchronize()
        print(name, "OK", flush=True)
    except Exception as e:
        print(name, "FAILED", str(e)[:200], flush=True)
        break
# grid.build in a plain (unconditional) capture
try:
    with wp.ScopedCapture(device=d) as cap:
        grid.build(pts, 0.02)
    wp.capture_launch(cap.graph); wp.synchronize(); print("grid.build unconditional OK")
except Exception as e:
    print("grid.build unconditional FAILED", str(e)[:200])
