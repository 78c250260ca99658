#version 330 core
// A text line drawn over the view: a textured rectangle in pixel coordinates, alpha blended.

#if defined VERTEX_SHADER

uniform vec2 viewport;     // width, height in pixels
uniform vec4 rect;         // x, y (top-left, pixels from the top-left corner), width, height

in vec2 in_corner;         // (0, 0) .. (1, 1)
out vec2 v_uv;

void main() {
    vec2 pixel = rect.xy + in_corner * rect.zw;
    vec2 ndc = vec2(pixel.x / viewport.x * 2.0 - 1.0, 1.0 - pixel.y / viewport.y * 2.0);
    gl_Position = vec4(ndc, 0.0, 1.0);
    v_uv = in_corner;
}

#elif defined FRAGMENT_SHADER

uniform sampler2D text;    // RGBA, row 0 at the top
in vec2 v_uv;
out vec4 f_color;

void main() {
    f_color = texture(text, v_uv);
}

#endif
