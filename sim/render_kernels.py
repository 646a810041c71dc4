"""Numba kernels of the capsule passes (`sim.render_capsules`): dressed and clean.

``cast_boxes`` generates the candidate pixels of every capsule itself (the rows of its pixel box,
on each row the span whose rays meet its cylinder: `row_span`); per span `span_coverage` computes
the exact first hit of the capsule (`capsule_hit`'s values, shared with the clean pass) and the
covered fraction of each pixel (see `draw_capsule_arrays`) in one branch-free loop the compiler
vectorises, then the span's pixels update the z-buffer, keeping per pixel the nearest hit and
the largest coverage in front of the static layer. ``shade`` then groups the touched pixels by
the capsule they show, lights each group in one vectorised loop (`light_run`) and blends it
(`blend_run`). ``cast_clean`` is the clean scene's pass: exact hits only (`capsule_hit`),
z-tested and headlight-shaded in the same loop.

Indexing: the hot loops index arrays from 0 (slices of the row) or with unsigned integers,
because numba wraps a negative signed index around at every access, a branch per access that
also keeps the compiler from vectorising the loop.
``cache=True``: compiled once per machine (into ``__pycache__`` or ``NUMBA_CACHE_DIR``),
``nogil``: the two cameras' worker threads run them in parallel; ``FASTMATH``: the fast-math
flags that keep inf.
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: LLVM's fast-math flags the kernels may use: reassociation, reciprocals, contractions (fused
#: multiply-add), approximate functions and signed zeros, but not "no inf / no NaN": a miss is
#: t = inf and the z-buffer's empty value is inf, which those flags would let the compiler drop.
FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}


@numba.njit(cache=True, nogil=True)
def capsule_boxes(p0, p1, radius, origin, R, fx, fy, cx, cy, h, w):
    """(M, 4) int64 pixel boxes (v0, v1, u0, u1) of capsules (ends ``p0``, ``p1`` (M, 3),
    ``radius`` (M,), world) seen from a camera at ``origin`` with rotation ``R`` (camera axes in
    world columns): the image box of the cubes around both end spheres, one pixel out on the
    low side and two on the high side, clipped to the image (see
    `sim.render_capsules.capsule_boxes`); a corner at or behind the lens: the whole image;
    all of them: empty. One pass instead of a dozen numpy calls on (M, 16, 3) temporaries."""
    m = p0.shape[0]
    boxes = np.zeros((m, 4), dtype=np.int64)
    for o in range(m):
        r = radius[o]
        u_lo, u_hi, v_lo, v_hi = np.inf, -np.inf, np.inf, -np.inf
        behind = 0
        for e in range(2):
            end = p0[o] if e == 0 else p1[o]
            for corner in range(8):
                q0 = end[0] + r * (1.0 if corner & 4 else -1.0) - origin[0]
                q1 = end[1] + r * (1.0 if corner & 2 else -1.0) - origin[1]
                q2 = end[2] + r * (1.0 if corner & 1 else -1.0) - origin[2]
                x = q0 * R[0, 0] + q1 * R[1, 0] + q2 * R[2, 0]
                y = q0 * R[0, 1] + q1 * R[1, 1] + q2 * R[2, 1]
                z = q0 * R[0, 2] + q1 * R[1, 2] + q2 * R[2, 2]
                if z <= 1e-6:
                    behind += 1
                    continue
                u, v = fx * x / z + cx, fy * y / z + cy
                u_lo, u_hi = min(u_lo, u), max(u_hi, u)
                v_lo, v_hi = min(v_lo, v), max(v_hi, v)
        if behind == 16:
            continue
        if behind > 0:
            boxes[o, 1], boxes[o, 3] = h, w
            continue
        boxes[o, 0] = min(max(math.floor(v_lo) - 1.0, 0.0), h)
        boxes[o, 1] = min(max(math.ceil(v_hi) + 2.0, 0.0), h)
        boxes[o, 2] = min(max(math.floor(u_lo) - 1.0, 0.0), w)
        boxes[o, 3] = min(max(math.ceil(u_hi) + 2.0, 0.0), w)
    return boxes


@numba.njit(cache=True, nogil=True, fastmath=FASTMATH, error_model="numpy")
def row_span(box, kc, y, fx, cx):
    """The column span [lo, hi) of box row ``y`` (normalised image y) whose rays meet the
    capsule's infinite cylinder (``kc``: its row of `_capsule_constants`); lo >= hi: none.
    h(x) = qa x^2 + qb x + qc >= 0 on the row (see `sim.render_capsules`)."""
    lo, hi = box[2], box[3]
    a0, abar = kc[0], kc[1] * y + kc[2]
    beta1, beta0 = kc[3] - kc[6] * a0, kc[4] * y + kc[5] - kc[6] * abar
    big_c = kc[10]
    qa = beta1 * beta1 - big_c * (1.0 - a0 * a0)
    qb = 2.0 * beta1 * beta0 + 2.0 * big_c * a0 * abar
    qc = beta0 * beta0 - big_c * (y * y + 1.0 - abar * abar)
    if qa < -1e-12 and big_c > 0:
        disc = qb * qb - 4.0 * qa * qc
        if disc < 0.0:
            return lo, lo
        root = math.sqrt(disc)
        x1, x2 = (-qb + root) / (2.0 * qa), (-qb - root) / (2.0 * qa)
        lo = max(lo, np.int64(math.floor(fx * x1 + cx)))
        hi = min(hi, np.int64(math.ceil(fx * x2 + cx)) + 1)
    return lo, max(hi, lo)


@numba.njit(cache=True, nogil=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def capsule_hit(da, wd0, dd, wa, c0, length):
    """The first hit of a pixel's ray with a capsule (Quilez's intersection, see
    `sim.render_capsules`): (t, root), t the depth of the hit (inf: none in front of the lens),
    root = sqrt of the hit quadratic's discriminant (r |n . d|, the shading's term). The ray's
    terms: da = a . d, wd0 = w0 . d, dd = d . d; the capsule's: wa = w0 . a, c0 = |w0|^2 - r^2,
    its axis' length. The infinite cylinder first (a miss there misses the capsule); a hit
    beyond an end of the segment is replaced by the first hit of that end's sphere. Inlined
    in the kernels at numba's IR level."""
    big_a = max(dd - da * da, 1e-12)
    b = wd0 - wa * da
    h = b * b - big_a * (c0 - wa * wa)
    if h < 0.0:
        return np.inf, 0.0
    root = math.sqrt(h)
    t = (-b - root) / big_a
    s = wa + t * da
    if s < 0.0 or s > length:
        wde = wd0 - length * da if s > length else wd0
        ce = c0 + length * (length - 2.0 * wa) if s > length else c0
        he = wde * wde - dd * ce
        if he < 0.0:
            return np.inf, 0.0
        root = math.sqrt(he)
        t = (-wde - root) / dd
    if t <= 0.0:  # behind the lens
        return np.inf, 0.0
    return t, root


@numba.njit(cache=True, nogil=True, fastmath=FASTMATH, error_model="numpy")
def span_coverage(x, a0, abar, w00, w0bar, e, wa, c0, length, r, inv_fx, t_hit, t_front, alpha):
    """Over pixels of one row of one capsule (``x`` their normalised image x): ``t_hit`` the
    depth of the capsule's first hit (inf: none; `capsule_hit`), ``t_front`` that hit or, on a
    miss, the depth of the ray's closest approach to the segment, ``alpha`` the pixel's covered
    fraction (see `draw_capsule_arrays`). Branch-free (selects, not jumps: both sides of each
    case are computed) and indexed from 0, so that the compiler vectorises the loop; the values
    are those of the branching code."""
    for u in range(x.size):
        xi = x[u]
        da = a0 * xi + abar
        wd0 = w00 * xi + w0bar
        dd = xi * xi + e
        big_a = max(dd - da * da, 1e-12)
        b = wd0 - wa * da
        # the first hit: the cylinder, else the sphere of the end its hit lies beyond
        h = b * b - big_a * (c0 - wa * wa)
        t = (-b - math.sqrt(max(h, 0.0))) / big_a
        s = wa + t * da
        far = s > length
        wde = wd0 - length * da if far else wd0
        ce = c0 + length * (length - 2.0 * wa) if far else c0
        he = wde * wde - dd * ce
        beyond = (s < 0.0) | far
        t = (-wde - math.sqrt(max(he, 0.0))) / dd if beyond else t
        miss = (h < 0.0) | (beyond & (he < 0.0)) | (t <= 0.0)
        t = np.inf if miss else t
        # the ray's closest approach to the segment: its distance delta from the axis
        t_close = -b / big_a
        s_close = wa + t_close * da
        w_end = wd0 - length * da if s_close > length else wd0
        c_end = c0 + length * (length - 2.0 * wa) if s_close > length else c0
        at_end = (s_close < 0.0) | (s_close > length)
        delta2_end = r * r - (w_end * w_end - dd * c_end) / dd
        delta2_mid = r * r - (b * b - big_a * (c0 - wa * wa)) / big_a
        delta2 = delta2_end if at_end else delta2_mid
        t_close = -w_end / dd if at_end else t_close
        delta = math.sqrt(max(delta2, 0.0))
        tf = t if t < np.inf else t_close
        half = max(tf, 1e-3) * math.sqrt(dd) * 0.5 * inv_fx
        a = (min(delta + r, half) - max(delta - r, -half)) / (2.0 * half)
        t_hit[u] = t
        t_front[u] = tf
        alpha[u] = min(max(a, 0.0), 1.0)


@numba.njit(cache=True, nogil=True, fastmath=FASTMATH, error_model="numpy")
def cast_boxes(
    boxes, kc, c0_true, radius, x_u, y_v, fx, cx, z_static, zb, best_alpha, best_owner, best_t,
    hit_owner, capacity,
):  # fmt: skip
    """The cast over the candidates of every capsule, generated here: the rows of its pixel box
    (``boxes`` (M, 4)), on each row the span `row_span` of the inflated capsule (``kc`` its
    constants, ``c0_true`` (M,) the c0 of the true radius). Each span's hits and coverage come
    from `span_coverage` (vectorised), then the z-buffer and the coverage are updated pixel by
    pixel in capsule order. Returns (touched, touched_v, count): the flat indices of the touched
    pixels and their rows; ``capacity`` bounds the number of candidates (the boxes' area)."""
    w = x_u.size
    inv_fx = 1.0 / fx
    touched = np.empty(capacity, dtype=np.uint32)
    touched_v = np.empty(capacity, dtype=np.int32)
    t_hit = np.empty(w)
    t_front = np.empty(w)
    coverage = np.empty(w)
    count = 0
    for o in range(boxes.shape[0]):
        r = radius[o]
        a0, w00, wa, c0, length = kc[o, 0], kc[o, 3], kc[o, 6], c0_true[o], kc[o, 8]
        for v in range(boxes[o, 0], boxes[o, 1]):
            y = y_v[v]
            lo, hi = row_span(boxes[o], kc[o], y, fx, cx)
            if lo >= hi:
                continue
            abar, w0bar, e = kc[o, 1] * y + kc[o, 2], kc[o, 4] * y + kc[o, 5], y * y + 1.0
            n = hi - lo
            span_coverage(
                x_u[lo:hi], a0, abar, w00, w0bar, e, wa, c0, length, r, inv_fx, t_hit[:n],
                t_front[:n], coverage[:n],
            )  # fmt: skip
            # the row's pixels as slices indexed from 0: no negative-index wraparound per access
            first = v * w + lo
            zs, zr = z_static[first : first + n], zb[first : first + n]
            ba, bo = best_alpha[first : first + n], best_owner[first : first + n]
            bt, ho = best_t[first : first + n], hit_owner[first : first + n]
            for j in range(n):
                tf = t_front[j]
                if tf <= 0.0 or tf >= zs[j]:
                    continue
                t = t_hit[j]
                hit = t < np.inf
                alpha = coverage[j]
                if alpha <= 0.004 and not hit:
                    continue
                if ba[j] < 0.0:
                    touched[count] = first + j
                    touched_v[count] = v
                    count += 1
                    ba[j] = 0.0
                if alpha > ba[j]:
                    ba[j] = alpha
                    bo[j] = o
                    bt[j] = tf
                if hit and t < zr[j]:
                    zr[j] = t
                    ho[j] = o
    return touched, touched_v, count


@numba.njit(cache=True, nogil=True, fastmath=FASTMATH, error_model="numpy")
def cast_clean(
    boxes, kc, x_u, y_v, fx, cx, inv_norm, ambient, rgb, zb, depth, color, label, label_of,
):  # fmt: skip
    """The clean scene's capsule pass: every capsule's candidates (`row_span` of its box rows),
    the exact first hit of the capsule (its cylinder within the segment, else the end sphere
    on the side of the cylinder's hit),
    written where it is nearer than ``zb`` (flat float32, inf = empty; updated): depth, label
    and the headlight-shaded colour ``ambient + (1 - ambient) |n . d_hat|`` times the capsule's
    ``rgb`` (M, 3) float64. ``kc`` carries the true radii (c0 = |w0|^2 - r^2, 1 / r)."""
    w = x_u.size
    for o in range(boxes.shape[0]):
        a0, w00, wa, c0, length, inv_r = kc[o, 0], kc[o, 3], kc[o, 6], kc[o, 7], kc[o, 8], kc[o, 9]
        for v in range(boxes[o, 0], boxes[o, 1]):
            y = y_v[v]
            lo, hi = row_span(boxes[o], kc[o], y, fx, cx)
            if lo >= hi:
                continue
            abar, w0bar, e = kc[o, 1] * y + kc[o, 2], kc[o, 4] * y + kc[o, 5], y * y + 1.0
            # the row's pixels as slices indexed from 0: no negative-index wraparound per access
            first, n = v * w + lo, hi - lo
            xs, zr, dr = x_u[lo:hi], zb[first : first + n], depth[first : first + n]
            lr, nr, cr = label[first : first + n], inv_norm[first : first + n], color[first:]
            for j in range(n):
                xi = xs[j]
                da = a0 * xi + abar
                wd0 = w00 * xi + w0bar
                dd = xi * xi + e
                t, root = capsule_hit(da, wd0, dd, wa, c0, length)
                if not t < zr[j]:
                    continue
                zr[j] = t
                dr[j] = t
                lr[j] = label_of[o]
                shade = ambient + (1.0 - ambient) * min(root * inv_r * nr[j], 1.0)
                for ch in range(3):
                    cr[j, ch] = np.uint8(shade * rgb[o, ch])


@numba.njit(cache=True, nogil=True, fastmath=FASTMATH, error_model="numpy")
def light_run(d0, d1, t, inv_norm, lit, spec, p0, axis, length, gloss, lamp, ambient):
    """Lamp light and highlight of pixels of one capsule (the camera's frame: its
    ray t (d0, d1, 1), 1 / |d| ``inv_norm``; ``p0``, ``axis`` (3,), ``length`` and ``gloss`` the
    capsule's): ``lit`` the albedo's factor (ambient + diffuse: wrapped Lambert toward the lamp,
    a weak headlight fill), ``spec`` the white Blinn-Phong highlight. Branch-free, so that the
    compiler vectorises the loop."""
    a0, a1, a2 = axis[0], axis[1], axis[2]
    c0, c1, c2 = p0[0], p0[1], p0[2]
    m0, m1, m2 = lamp[0], lamp[1], lamp[2]
    for j in range(t.size):
        q0, q1, q2 = t[j] * d0[j], t[j] * d1[j], t[j]
        e0, e1, e2 = q0 - c0, q1 - c1, q2 - c2
        s = e0 * a0 + e1 * a1 + e2 * a2
        s = min(max(s, 0.0), length)
        n0, n1, n2 = e0 - s * a0, e1 - s * a1, e2 - s * a2
        inv = 1.0 / max(math.sqrt(n0 * n0 + n1 * n1 + n2 * n2), 1e-12)
        n0, n1, n2 = n0 * inv, n1 * inv, n2 * inv
        inv = -float(inv_norm[j])
        v0, v1, v2 = d0[j] * inv, d1[j] * inv, inv
        l0, l1, l2 = m0 - q0, m1 - q1, m2 - q2
        inv = 1.0 / math.sqrt(l0 * l0 + l1 * l1 + l2 * l2)
        l0, l1, l2 = l0 * inv, l1 * inv, l2 * inv
        nl = n0 * l0 + n1 * l1 + n2 * l2
        nv = abs(n0 * v0 + n1 * v1 + n2 * v2)
        diffuse = 0.75 * min(max((nl + 0.35) / 1.35, 0.0), 1.0) + 0.25 * nv
        lit[j] = ambient + (1.0 - ambient) * diffuse
        h0, h1, h2 = l0 + v0, l1 + v1, l2 + v2
        nh = n0 * h0 + n1 * h1 + n2 * h2
        nh2 = nh * nh / max(h0 * h0 + h1 * h1 + h2 * h2, 1e-24)  # cos^2 of the half angle
        nh8 = nh2 * nh2
        nh8 = nh8 * nh8
        shine = gloss * 160.0 * nh8 * nh8 * nh8  # cos^24
        spec[j] = shine if (gloss > 0.0) & (nh > 0.0) else 0.0


@numba.njit(cache=True, nogil=True, fastmath=FASTMATH, error_model="numpy")
def shade(
    touched,
    touched_v,
    count,
    x_u,
    y_v,
    inv_norm,
    p0,
    axis,
    length,
    rgb,
    gloss,
    lamp,
    ambient,
    zb,
    best_alpha,
    best_owner,
    best_t,
    hit_owner,
    color,
    depth,
    label,
    label_of,
    lut,
):
    """Light, tone-map (``lut`` (256, 3) uint8, the camera's curve), blend and write the touched
    pixels (see `draw_capsule_arrays`); resets the scratch entries it read (best_alpha -1,
    hit_owner -1) so the same scratch serves the next frame.

    In the camera's frame (``p0``, ``axis``, ``lamp`` given in it): the ray of pixel (u, v) is
    t (x_u, y_v, 1) and 1 / |d| is ``inv_norm``, so no rotation, norm or division by the image
    width is left per pixel (``touched_v``: the touched pixels' rows). The pixels are grouped
    by the capsule they show (a counting sort), so that each capsule's light is one vectorised
    loop (`light_run`); the tone curve and the blend follow pixel by pixel."""
    w = x_u.size
    m = p0.shape[0]
    # unsigned indices below: numba wraps negative signed ones around at every access
    owner = np.empty(count, dtype=np.uint32)
    start = np.zeros(m + 1, dtype=np.int64)
    for k in range(count):
        p = touched[k]
        o = hit_owner[p]
        if o >= 0:
            depth[p] = zb[p]
            label[p] = label_of[o]
        else:
            o = best_owner[p]
        owner[k] = o
        start[np.uint32(o) + 1] += 1
    for o in range(m):
        start[o + 1] += start[o]
    # the touched pixels' rays, depth and coverage in the order of their capsules
    order = np.empty(count, dtype=np.uint32)
    d0, d1 = np.empty(count), np.empty(count)
    t, inv_n = np.empty(count), np.empty(count, dtype=np.float32)
    alpha = np.empty(count, dtype=np.float32)
    fill = start[:m].astype(np.uint32)
    for k in range(count):
        p = touched[k]
        o = owner[k]
        j = fill[o]
        fill[o] += 1
        order[j] = p
        row = touched_v[k]
        d0[j], d1[j] = x_u[np.uint32(p - row * w)], y_v[np.uint32(row)]
        t[j] = zb[p] if hit_owner[p] >= 0 else best_t[p]
        inv_n[j] = inv_norm[p]
        alpha[j] = best_alpha[p]
        best_alpha[p] = -1.0
        hit_owner[p] = -1
    lit, spec = np.empty(count), np.empty(count)
    for o in range(m):
        lo, hi = start[o], start[o + 1]
        light_run(
            d0[lo:hi], d1[lo:hi], t[lo:hi], inv_n[lo:hi], lit[lo:hi], spec[lo:hi], p0[o],
            axis[o], length[o], gloss[o], lamp, ambient,
        )  # fmt: skip
        blend_run(order[lo:hi], alpha[lo:hi], lit[lo:hi], spec[lo:hi], rgb[o], lut, color)


@numba.njit(cache=True, nogil=True, fastmath=FASTMATH, error_model="numpy")
def blend_run(order, alpha, lit, spec, rgb, lut, color):
    """Tone-map (``lut``) the lit colour of pixels ``order`` of one capsule (albedo ``rgb``)
    and blend it by its coverage ``alpha`` over what ``color`` holds there."""
    for j in range(order.size):
        p = order[j]
        a = alpha[j]
        for c in range(3):
            own = lut[np.uint32(min(max(lit[j] * rgb[c] + spec[j], 0.0), 255.0)), c]
            if a >= 1.0:  # covered: the blend below would give ``own`` exactly
                color[p, c] = own
            else:
                value = a * own + (1.0 - a) * color[p, c]
                color[p, c] = np.uint32(min(max(value + 0.5, 0.0), 255.0))
