"""Shadow kernels: the visibility of each light at a sample, from shadow maps; the transparent casters' lists.

A shadow map (built by :mod:`surfcli.shadows` with the ordinary fill, one
depth-only pass per map) holds, per texel, the depth of the nearest opaque
surface seen from the light, in world units: along the light's direction from
the map's near plane (an orthographic map, for directional and parallel-point
lights), or along the face's axis from the lamp (each face of a point light's
cube map).  Empty texels hold +inf.

:func:`_shadow_pass` computes, for each drawn sample of a band and each
shadow-casting light (a row of ``shadow_info``, columns ``S_*`` of
:mod:`surfcli.kernels.program`), the fraction of that light that reaches the
sample, from the sample's varyings only (its eye-space position and normal),
never from its screen position, so that any buffer of samples can be shaded.

* The receiver's depth d is compared with the map's after a slope-scaled bias:
  b = texel (S_BIAS + S_SLOPE tan a) + S_EPS, a the angle between the
  receiver's normal and the direction to the light (tan a capped at
  SLOPE_CAP).  A texel lights the receiver when its depth >= d - b.
* Percentage-closer filtering: the four texels around the receiver's map
  position, weighted bilinearly.  When all four agree the result is exactly 1
  or 0 (no rounding), so an unshadowed sample is lit bit for bit as without
  shadows.
* Softness (S_SOFT = tan r, r the light's angular radius): the blockers'
  mean depth z_b is found in a search region, and the filter then covers the
  penumbra an area light of that radius would cast, (d - z_b) tan r either
  way (as PCSS does), each with a disc of taps turned by an angle hashed from
  the map position (a fine noise instead of steps).
* Transparent casters: each texel has a list of the transparent fragments,
  nearest first, with the transmission after each (the product of (1 - alpha)
  of it and those before): a tap's light is multiplied by the transmission of
  the fragments nearer than d - b.
"""

from __future__ import annotations

import math

import numpy as np

from . import kernel
from .lighting import _light_sum
from .program import (CUBE_FACES, P_NORMAL, P_POS, P_SHADE, P_SHADOW_COS, P_SHADOW_MAPPED, P_SHADOW_RATIO,
                      P_SHADOW_TERMS, P_SHADOWS, S_BIAS, S_DIR, S_EPS, S_KIND, S_LIST_DATA, S_LISTS,
                      S_M, S_NU, S_NV, S_OFFSET, S_SLOPE, S_SOFT, S_TEXEL, S_UNIT, SHADE_FACE, SMAP_CUBE)

SLOPE_CAP = 200.0          # tan a at most this (a receiver within 0.3 degrees of grazing)
SEARCH_CAP = 24.0          # the softness's blocker search and filter reach at most this many texels
SOFT_TAPS = 16             # taps of the softness's blocker search and of its filter: a turned spiral disc
_CUBE = np.array(CUBE_FACES, dtype=np.float64)      # (6, 3, 3): each face's axis F, right R and up U


@kernel(inline=True)
def _block(nu, iu, iv):
    """The element of texel (iu, iv) in a map stored in 4 x 4 blocks (one cache line each),
    row-major blocks of row-major texels (nu a multiple of 4): a filter's taps share lines."""
    return (((iv >> 2) * (nu >> 2) + (iu >> 2)) << 4) + ((iv & 3) << 2) + (iu & 3)


@kernel(inline=True)
def _tap(smaps, off, nu, nv, iu, iv, d, lists, data, sindex):
    """The light a texel lets through to depth d: 0 behind an opaque surface, else the
    transmission of the transparent fragments nearer than d; 1 outside the map."""
    if iu < 0 or iv < 0 or iu >= nu or iv >= nv:
        return 1.0
    if smaps[off + _block(nu, iu, iv)] < d:
        return 0.0
    idx = iv * nu + iu
    if lists < 0:
        return 1.0
    t = 1.0
    for k in range(sindex[lists + idx], sindex[lists + idx + 1]):
        if smaps[data + 2 * k] < d:
            t = np.float64(smaps[data + 2 * k + 1])
        else:
            break
    return t


@kernel(inline=True)
def _pcf(smaps, off, nu, nv, u, v, d, lists, data, sindex):
    """The bilinear percentage-closer filter of the four texels around map position (u, v)
    (texel centres at integers + 0.5): exactly 1 or 0 where they agree."""
    fu = u - 0.5
    fv = v - 0.5
    iu = int(math.floor(fu))
    iv = int(math.floor(fv))
    wu = fu - iu
    wv = fv - iv
    t00 = _tap(smaps, off, nu, nv, iu, iv, d, lists, data, sindex)
    t10 = _tap(smaps, off, nu, nv, iu + 1, iv, d, lists, data, sindex)
    t01 = _tap(smaps, off, nu, nv, iu, iv + 1, d, lists, data, sindex)
    t11 = _tap(smaps, off, nu, nv, iu + 1, iv + 1, d, lists, data, sindex)
    if t00 == t10 and t00 == t01 and t00 == t11:
        return t00
    return (1.0 - wv) * ((1.0 - wu) * t00 + wu * t10) + wv * ((1.0 - wu) * t01 + wu * t11)


@kernel(inline=True)
def _soft(smaps, off, nu, nv, u, v, d, b, slope_b, dn, unit, soft, texel, lists, data, sindex):
    """Percentage-closer soft shadows at map position (u, v), receiver depth d (map units; dn
    world units from the light's near plane, unit world units per map unit), bias b (plus
    slope_b per texel of filter radius): the blockers' mean depth z_b in a search region sets
    the filter's radius (d - z_b) unit soft / texel."""
    reach = min(dn * soft / texel, SEARCH_CAP)
    if reach < 1.0:
        return _pcf(smaps, off, nu, nv, u, v, d - b, lists, data, sindex)
    # the taps: a disc of SOFT_TAPS points (golden-angle spiral), turned by an angle hashed from
    # the map position, so that the filter's steps become a fine noise the supersampling averages
    h = math.sin(u * 12.9898 + v * 78.233) * 43758.5453
    turn = (h - math.floor(h)) * 6.283185307179586
    n = 0
    zsum = 0.0
    for k in range(SOFT_TAPS):
        rad = math.sqrt((k + 0.5) / SOFT_TAPS) * reach
        ang = turn + k * 2.399963229728653
        iu = int(math.floor(u + rad * math.cos(ang)))
        iv = int(math.floor(v + rad * math.sin(ang)))
        if iu < 0 or iv < 0 or iu >= nu or iv >= nv:
            continue
        z = np.float64(smaps[off + _block(nu, iu, iv)])
        if z < d - b - slope_b * rad:
            n += 1
            zsum += z
    if n == 0:
        return 1.0
    r = min((d - zsum / n) * unit * soft / texel, SEARCH_CAP)
    if r < 1.0:
        return _pcf(smaps, off, nu, nv, u, v, d - b, lists, data, sindex)
    total = 0.0
    for k in range(SOFT_TAPS):
        rad = math.sqrt((k + 0.5) / SOFT_TAPS) * r
        ang = turn + k * 2.399963229728653
        total += _pcf(smaps, off, nu, nv, u + rad * math.cos(ang), v + rad * math.sin(ang),
                      d - b - slope_b * rad, lists, data, sindex)
    return total * (1.0 / SOFT_TAPS)


@kernel(inline=True)
def _pcf_opaque(smaps, off, nu, nv, u, v, d):
    """:func:`_pcf` without transparent casters."""
    fu = u - 0.5
    fv = v - 0.5
    iu = int(math.floor(fu))
    iv = int(math.floor(fv))
    if iu >= 0 and iv >= 0 and iu + 1 < nu and iv + 1 < nv:
        t00 = smaps[off + _block(nu, iu, iv)] >= d
        t10 = smaps[off + _block(nu, iu + 1, iv)] >= d
        t01 = smaps[off + _block(nu, iu, iv + 1)] >= d
        t11 = smaps[off + _block(nu, iu + 1, iv + 1)] >= d
    else:
        t00 = _tap(smaps, off, nu, nv, iu, iv, d, -1, 0, smaps) == 1.0
        t10 = _tap(smaps, off, nu, nv, iu + 1, iv, d, -1, 0, smaps) == 1.0
        t01 = _tap(smaps, off, nu, nv, iu, iv + 1, d, -1, 0, smaps) == 1.0
        t11 = _tap(smaps, off, nu, nv, iu + 1, iv + 1, d, -1, 0, smaps) == 1.0
    if t00 and t10 and t01 and t11:
        return 1.0
    if not (t00 or t10 or t01 or t11):
        return 0.0
    wu = fu - iu
    wv = fv - iv
    return ((1.0 - wv) * ((1.0 - wu) * np.float64(t00) + wu * np.float64(t10))
            + wv * ((1.0 - wu) * np.float64(t01) + wu * np.float64(t11)))


@kernel
def _shadow_pass(prim, vbuf, prog, face_f, face_b, shadow_maps, shadow_index, shadow_info, r0, c0, hs, ws,
                 sbuf):
    """sbuf[k, j, i] (f4) = the fraction of shadow-casting light k (row k of shadow_info) that
    reaches drawn sample (r0 + j, c0 + i), from its eye-space position (planes P_POS) and the
    cosine between its normal and the direction to the light (from the normal planes P_NORMAL),
    or the bias that cosine gives, signed as the cosine (planes P_SHADOW_COS, the face tables'
    columns for flat shading: computed at the vertices or faces by surfcli.shadows.vertex_bias).  A sample whose
    visible side faces away from the light gets 1: the light adds nothing there anyway.  One
    loop over the samples per light."""
    ns = prog[P_SHADOWS]
    kx = prog[P_POS]
    kn = prog[P_NORMAL]
    flat = prog[P_SHADE] == SHADE_FACE
    kc = prog[P_SHADOW_COS]
    pixel = kc < 0
    if prog[P_SHADOW_MAPPED] == 1:
        _mapped_pass(prim, vbuf, prog, shadow_maps, shadow_info, r0, c0, hs, ws, sbuf)
        return
    for k in range(ns):
        nu = int(shadow_info[k, S_NU])
        nv = int(shadow_info[k, S_NV])
        off0 = int(shadow_info[k, S_OFFSET])
        lists0 = int(shadow_info[k, S_LISTS])
        data = int(shadow_info[k, S_LIST_DATA])
        soft = shadow_info[k, S_SOFT]
        cube = int(shadow_info[k, S_KIND]) == SMAP_CUBE
        bias0 = shadow_info[k, S_BIAS]
        slope = shadow_info[k, S_SLOPE]
        eps = shadow_info[k, S_EPS]
        texel0 = shadow_info[k, S_TEXEL]
        m00 = shadow_info[k, S_M]
        m01 = shadow_info[k, S_M + 1]
        m02 = shadow_info[k, S_M + 2]
        m03 = shadow_info[k, S_M + 3]
        m10 = shadow_info[k, S_M + 4]
        m11 = shadow_info[k, S_M + 5]
        m12 = shadow_info[k, S_M + 6]
        m13 = shadow_info[k, S_M + 7]
        m20 = shadow_info[k, S_M + 8]
        m21 = shadow_info[k, S_M + 9]
        m22 = shadow_info[k, S_M + 10]
        m23 = shadow_info[k, S_M + 11]
        ex = shadow_info[k, S_DIR]
        ey = shadow_info[k, S_DIR + 1]
        ez = shadow_info[k, S_DIR + 2]
        half = 0.5 * (nu - 2)
        unit = shadow_info[k, S_UNIT]
        simple = lists0 < 0 and soft == 0.0
        for j in range(hs):
            sj = r0 + j
            prow = prim[sj]
            xr = vbuf[kx, sj]
            yr = vbuf[kx + 1, sj]
            zr = vbuf[kx + 2, sj]
            srow = sbuf[k, j]
            for i in range(ws):
                si = c0 + i
                p = prow[si]
                if p < 0:
                    continue
                x = np.float64(xr[si])
                y = np.float64(yr[si])
                z = np.float64(zr[si])
                nx = 0.0
                ny = 0.0
                nz = 0.0
                c = 1.0
                if pixel:
                    nx = np.float64(vbuf[kn, sj, si])
                    ny = np.float64(vbuf[kn + 1, sj, si])
                    nz = np.float64(vbuf[kn + 2, sj, si])
                elif flat:
                    c = np.float64(face_f[p >> 1, kc + k])
                else:
                    c = np.float64(vbuf[kc + k, sj, si])
                nn = math.sqrt(nx * nx + ny * ny + nz * nz)
                off = off0
                lists = lists0
                if cube:
                    tx = x - m00
                    ty = y - m01
                    tz = z - m02
                    ax = abs(tx)
                    ay = abs(ty)
                    az = abs(tz)
                    if ax >= ay and ax >= az:
                        face = 0 if tx > 0.0 else 1
                    elif ay >= az:
                        face = 2 if ty > 0.0 else 3
                    else:
                        face = 4 if tz > 0.0 else 5
                    m = tx * _CUBE[face, 0, 0] + ty * _CUBE[face, 0, 1] + tz * _CUBE[face, 0, 2]
                    if not m > 0.0:
                        srow[i] = 1.0
                        continue
                    u = (tx * _CUBE[face, 1, 0] + ty * _CUBE[face, 1, 1] + tz * _CUBE[face, 1, 2]) / m * half + 0.5 * nu
                    v = 0.5 * nu - (tx * _CUBE[face, 2, 0] + ty * _CUBE[face, 2, 1] + tz * _CUBE[face, 2, 2]) / m * half
                    off += face * nu * nu
                    if lists >= 0:
                        lists += face * (nu * nu + 1)
                    d = m
                    texel = texel0 * m
                    if pixel:
                        rr = math.sqrt(tx * tx + ty * ty + tz * tz)
                        c = -(nx * tx + ny * ty + nz * tz) / (rr * nn) if rr * nn > 0.0 else 1.0
                else:
                    u = m00 * x + m01 * y + m02 * z + m03
                    v = m10 * x + m11 * y + m12 * z + m13
                    d = m20 * x + m21 * y + m22 * z + m23
                    texel = texel0
                    if pixel:
                        c = (nx * ex + ny * ey + nz * ez) / nn if nn > 0.0 else 1.0
                if (p & 1) == 1:
                    c = -c
                if not c > 0.0:
                    srow[i] = 1.0                      # the light does not reach this side
                    continue
                if pixel:
                    c = min(c, 1.0)
                    tan_a = math.sqrt(max(1.0 - c * c, 0.0)) / c if c > 1.0 / SLOPE_CAP else SLOPE_CAP
                    b = texel * (bias0 + slope * tan_a) + eps
                else:
                    # the planes carry the bias itself (signed as the cosine), made at the vertices
                    b = c
                    tan_a = max((b - eps) / (texel * slope) - bias0 / slope, 0.0)
                if simple:
                    srow[i] = _pcf_opaque(shadow_maps, off, nu, nv, u, v, d - b)
                elif soft > 0.0:
                    dn = d if cube else (d + 1.0) * unit
                    srow[i] = _soft(shadow_maps, off, nu, nv, u, v, d, b, texel * tan_a / unit, dn, unit, soft,
                                    texel, lists, data, shadow_index)
                else:
                    srow[i] = _pcf(shadow_maps, off, nu, nv, u, v, d - b, lists, data, shadow_index)


@kernel
def _mapped_pass(prim, vbuf, prog, shadow_maps, shadow_info, r0, c0, hs, ws, sbuf):
    """:func:`_shadow_pass` for P_SHADOW_MAPPED: the planes hold each light's map position and
    depth less the bias (orthographic, hard, opaque maps); with P_SHADOW_RATIO a light whose
    share of the colour is 0 at the sample (it faces away) is not looked up."""
    ns = prog[P_SHADOWS]
    kx = prog[P_POS]
    kt = prog[P_SHADOW_TERMS]
    ratio = prog[P_SHADOW_RATIO] == 1
    for k in range(ns):
        nu = int(shadow_info[k, S_NU])
        nv = int(shadow_info[k, S_NV])
        off = int(shadow_info[k, S_OFFSET])
        for j in range(hs):
            sj = r0 + j
            prow = prim[sj]
            ur = vbuf[kx + 3 * k, sj]
            vr = vbuf[kx + 3 * k + 1, sj]
            dr = vbuf[kx + 3 * k + 2, sj]
            qr = vbuf[kt + k, sj]
            srow = sbuf[k, j]
            for i in range(ws):
                si = c0 + i
                if prow[si] < 0:
                    continue
                if ratio and not qr[si] > 0.0:
                    srow[i] = 1.0
                    continue
                srow[i] = _pcf_opaque(shadow_maps, off, nu, nv, np.float64(ur[si]), np.float64(vr[si]),
                                      np.float64(dr[si]))


@kernel
def _layer_count(pts, faces, valid, nu, nv, persp, start, cursor, data, alpha, fill):
    """The transparent casters' fragment lists of one map, in two calls.

    pts (n, 3) f8: the corners' map positions (u, v in texels) and depths (persp: a
    cube face's axis depths, interpolated as 1/depth); faces (m, 3) i4, those with
    valid[f] == 0 skipped.  A texel centre inside a triangle (or on its edges) is a
    fragment.  fill False: start[idx + 1] += the fragments at texel idx (row-major,
    nu x nv).  fill True: each fragment's (depth, 1 - alpha[f]) goes to data (f4, two
    per fragment) at its texel's list, cursor (the lists' next free entries) advancing.
    """
    for f in range(faces.shape[0]):
        if valid[f] == 0:
            continue
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        ax = pts[a, 0]
        ay = pts[a, 1]
        bx = pts[b, 0]
        by = pts[b, 1]
        cx = pts[c, 0]
        cy = pts[c, 1]
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if area == 0.0 or not math.isfinite(area):
            continue
        u0 = max(int(math.floor(min(ax, bx, cx) - 0.5)), 0)
        u1 = min(int(math.ceil(max(ax, bx, cx) - 0.5)), nu - 1)
        v0 = max(int(math.floor(min(ay, by, cy) - 0.5)), 0)
        v1 = min(int(math.ceil(max(ay, by, cy) - 0.5)), nv - 1)
        inv = 1.0 / area
        for iv in range(v0, v1 + 1):
            py = iv + 0.5
            for iu in range(u0, u1 + 1):
                px = iu + 0.5
                l0 = ((bx - px) * (cy - py) - (by - py) * (cx - px)) * inv
                l1 = ((cx - px) * (ay - py) - (cy - py) * (ax - px)) * inv
                l2 = 1.0 - l0 - l1
                if l0 < 0.0 or l1 < 0.0 or l2 < 0.0:
                    continue
                idx = iv * nu + iu
                if not fill:
                    start[idx + 1] += 1
                    continue
                if persp:
                    depth = 1.0 / (l0 / pts[a, 2] + l1 / pts[b, 2] + l2 / pts[c, 2])
                else:
                    depth = l0 * pts[a, 2] + l1 * pts[b, 2] + l2 * pts[c, 2]
                q = cursor[idx]
                cursor[idx] = q + 1
                data[2 * q] = np.float32(depth)
                data[2 * q + 1] = np.float32(1.0) - alpha[f]


@kernel
def _layer_sort(start, data):
    """Sort each list by depth (insertion sort: lists are short) and turn each entry's
    (1 - alpha) into the transmission after it (the product over the list so far)."""
    for t in range(start.shape[0] - 1):
        lo = start[t]
        hi = start[t + 1]
        for k in range(lo + 1, hi):
            dk = data[2 * k]
            ak = data[2 * k + 1]
            q = k - 1
            while q >= lo and data[2 * q] > dk:
                data[2 * q + 2] = data[2 * q]
                data[2 * q + 3] = data[2 * q + 1]
                q -= 1
            data[2 * q + 2] = dk
            data[2 * q + 3] = ak
        tr = 1.0
        for k in range(lo, hi):
            tr *= np.float64(data[2 * k + 1])
            data[2 * k + 1] = np.float32(tr)


@kernel
def _shadow_vertices(points, normals, lights, cast, mw, bias, lit_f, lit_b, prelit_f, prelit_b, out_f, out_b,
                     lo, hi):
    """Gouraud's varyings with shadows under grey lights and orthographic hard maps, at points[lo:hi]
    (P_SHADOW_MAPPED, P_SHADOW_RATIO): out (n, 3 + 4 ns) f4 per side = the lit colour (lit_f / lit_b),
    then each shadowed light's map position and depth less the bias (u, v, d - b), then its share
    D_l / D of the side's diffuse light (0 for a prelit side, whose colours are drawn as they are).

    points (n, 3) f8 world, normals (n, 3) f4 unit outward, lights (L, 12) f8 world (no specular),
    cast (ns,) i8 the shadowed lights' rows, mw (ns, 12) f8 each map's world -> (u, v, d) rows,
    bias (ns, 4) f8 each map's texel, bias texels, slope texels and depth tolerance (map units).
    """
    ns = cast.shape[0]
    ones = np.ones(lights.shape[0])
    one_hot = np.zeros(lights.shape[0])
    acc = np.zeros(12)
    own = np.zeros(12)
    amb = np.zeros(12)
    for v in range(lo, hi):
        x = points[v, 0]
        y = points[v, 1]
        z = points[v, 2]
        nx = np.float64(normals[v, 0])
        ny = np.float64(normals[v, 1])
        nz = np.float64(normals[v, 2])
        for c in range(12):
            acc[c] = 0.0
        _light_sum(x, y, z, nx, ny, nz, lights, ones, 0.0, 0.0, 0.0, 0.0, 1.0, acc, True)
        # the ambient part (every other light weighed 0), taken from each light's own sum below
        for c in range(12):
            amb[c] = 0.0
        _light_sum(x, y, z, nx, ny, nz, lights, one_hot, 0.0, 0.0, 0.0, 0.0, 1.0, amb, True)
        for c in range(3):
            out_f[v, c] = lit_f[v, c]
            out_b[v, c] = lit_b[v, c]
        for k in range(ns):
            li = cast[k]
            for c in range(12):
                own[c] = 0.0
            one_hot[li] = 1.0
            _light_sum(x, y, z, nx, ny, nz, lights, one_hot, 0.0, 0.0, 0.0, 0.0, 1.0, own, True)
            one_hot[li] = 0.0
            qf = (own[0] - amb[0]) / acc[0] if acc[0] > 0.0 else 0.0
            qb = (own[6] - amb[6]) / acc[6] if acc[6] > 0.0 else 0.0
            out_f[v, 3 + 3 * ns + k] = 0.0 if prelit_f else np.float32(qf)
            out_b[v, 3 + 3 * ns + k] = 0.0 if prelit_b else np.float32(qb)
            # the slope-scaled bias from the angle to the light (orthographic: its direction)
            cs = abs(nx * lights[li, 5] + ny * lights[li, 6] + nz * lights[li, 7])
            cs = min(max(cs, 1.0 / SLOPE_CAP), 1.0)
            tan_a = math.sqrt(max(1.0 - cs * cs, 0.0)) / cs
            b = bias[k, 0] * (bias[k, 1] + bias[k, 2] * tan_a) + bias[k, 3]
            u = mw[k, 0] * x + mw[k, 1] * y + mw[k, 2] * z + mw[k, 3]
            w = mw[k, 4] * x + mw[k, 5] * y + mw[k, 6] * z + mw[k, 7]
            d = mw[k, 8] * x + mw[k, 9] * y + mw[k, 10] * z + mw[k, 11] - b
            out_f[v, 3 + 3 * k] = np.float32(u)
            out_f[v, 4 + 3 * k] = np.float32(w)
            out_f[v, 5 + 3 * k] = np.float32(d)
            out_b[v, 3 + 3 * k] = np.float32(u)
            out_b[v, 4 + 3 * k] = np.float32(w)
            out_b[v, 5 + 3 * k] = np.float32(d)
