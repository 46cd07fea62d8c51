# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""GLSL sources of the two-layer mesh DRR renderer (paper Eq. 2), see :mod:`xdrr_ros.drr.renderer`.

Per instance ``i`` (one pose ``n`` seen in one view ``v``: ``i = n * n_views + v``) the storage buffer ``Inst``
holds four rows composed on the CPU in float64: ``clip_x``, ``clip_y``, ``clip_w`` (the view's 3x4 P turned
into a clip matrix, times the pose) and ``w_ref`` (the same depth row minus the depth of the object's centre).
The vertex shader emits ``alpha * (w - w_ref)``; ``w`` is linear in world space, so the perspective-correct
varying is exact, and the fragment adds it with the sign of the crossing.  The CPU multiplies the sum by the
per-pixel ray length per unit depth ``|M^-1 (u, v, 1)|`` afterwards (no square root per fragment).
"""

VERTEX_SHADER = """
#version 450
#extension GL_ARB_shader_viewport_layer_array : require

layout(location = 0) in vec3 in_pos;

layout(std430, binding = 0) readonly buffer Inst { vec4 inst[]; };      // 4 rows per instance
layout(std430, binding = 1) readonly buffer Modes { vec4 modes[]; };    // [k][2 * n_outer] (xyz, pad)
layout(std430, binding = 2) readonly buffer Coef { float coef[]; };     // [pose][k]

uniform int n_outer;       // vertices per layer: ids < n_outer are outer (alpha_outer), others inner
uniform int n_views;
uniform int n_modes;
uniform int inst_base;     // first instance row block of this draw in Inst
uniform int coef_base;     // first coefficient of this draw in Coef
uniform int layer_base;    // first layer of this draw
uniform int layer_pose;    // layer stride per pose
uniform int layer_view;    // layer stride per view
uniform float alpha_outer;
uniform float alpha_inner;

out float v_d;

void main() {
    int vid = gl_VertexID;
    int pose = gl_InstanceID / n_views;
    int view = gl_InstanceID - pose * n_views;
    vec3 p = in_pos;
    int nv = 2 * n_outer;
    for (int k = 0; k < n_modes; ++k) {
        p += coef[coef_base + pose * n_modes + k] * modes[k * nv + vid].xyz;
    }
    vec4 q = vec4(p, 1.0);
    int b = 4 * (inst_base + gl_InstanceID);
    float w = dot(inst[b + 2], q);
    float alpha = vid < n_outer ? alpha_outer : alpha_inner;
    v_d = alpha * dot(inst[b + 3], q);
    gl_Position = vec4(dot(inst[b], q), dot(inst[b + 1], q), 0.0, w);
    gl_Layer = layer_base + pose * layer_pose + view * layer_view;
}
"""

# gl_FrontFacing is configured (front_face = 'cw', see renderer) to mean "faces the source", i.e. the ray enters.
FRAGMENT_SHADER = """
#version 450
in float v_d;
layout(location = 0) out float f;
void main() {
    f = gl_FrontFacing ? -v_d : v_d;
}
"""
