#version 330 core
// The background: a vertical gradient from the top colour to the bottom one, drawn first over the
// whole picture (one triangle that covers it), without depth.

#if defined VERTEX_SHADER

out float v_down;  // 0 at the top of the picture, 1 at the bottom

void main() {
    vec2 corner = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));  // (0,0) (2,0) (0,2)
    gl_Position = vec4(corner * 2.0 - 1.0, 0.0, 1.0);
    v_down = 1.0 - corner.y;  // clip y = 2·corner.y − 1: 1 at the top (corner.y = 1), −1 at the bottom
}

#elif defined FRAGMENT_SHADER

uniform vec3 top;
uniform vec3 bottom;

in float v_down;
out vec4 f_color;

void main() {
    f_color = vec4(mix(top, bottom, clamp(v_down, 0.0, 1.0)), 1.0);
}

#endif
