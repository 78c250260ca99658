#version 330 core
// The shadow map: the terrain's (and its base's) depth seen from the light, orthographic. Drawn
// before the frame when shadows are on (ilmshade.render3d.scene.TerrainScene.prepare_shadows);
// the terrain program then compares each fragment's depth from the light with it. Tiles leave
// out their points beyond the grid's edge, as in the terrain program.

#if defined VERTEX_SHADER

uniform mat4 light_view_projection;
uniform bool tiled;
uniform int tile_points;

in vec3 in_position;
out vec2 v_uv;

void main() {
    gl_Position = light_view_projection * vec4(in_position, 1.0);
    v_uv = vec2(0.0);
    if (tiled) {
        int id = gl_VertexID;
        v_uv = (vec2(float(id % tile_points), float(id / tile_points)) + 0.5) / float(tile_points);
    }
}

#elif defined FRAGMENT_SHADER

uniform bool tiled;
uniform vec2 tile_extent;

in vec2 v_uv;

void main() {
    if (tiled && (v_uv.x > tile_extent.x || v_uv.y > tile_extent.y)) {
        discard;
    }
}

#endif
