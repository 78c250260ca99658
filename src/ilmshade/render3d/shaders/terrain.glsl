#version 330 core
// The terrain: Lambert from the light direction per fragment, times the ILM, times a colour
// (SPEC §3-§5). One file per program: ilmshade.render3d.scene.load_program compiles the
// VERTEX_SHADER and FRAGMENT_SHADER parts.
//
//   d = 1 - ILM, or stretched: clamp((1 - ILM - low) / (high - low), 0, 1) (ilmshade.contrast)
//   level = max(0, 1 - ilm_strength * d)
//   I = level * (ambient + (1 - ambient) * lit * max(0, N . L)) ; colour = ramp(height) * I
//
// lit is 1, or 0 where the shadow map says the light is blocked (shadows on). The ILM is the
// terrain's diffuse sky term, so a slope in shadow keeps ambient * level rather than going
// black. ilm_strength = 0 switches the ILM off (level is exactly 1); ambient = 0, no shadows
// and strength 1 without a stretch is the paper's Lambert x ILM. The stretch's two numbers are
// the 2-D path's (ilmshade.contrast.stretch). The base (solid) is drawn with the same light,
// a plain colour, no ILM and an ambient of at least 0.45.
//
// The full mesh takes N and the ILM from its vertices. The tiled level-of-detail path takes them
// from each tile's mipmapped texture instead (shade_from_texture), so a tile drawn with few
// triangles far away is still shaded from every grid point, filtered to the pixel. The texture
// holds (nx, ny, ILM) times the coverage v (1 with data, 0 without) and v itself: filtering
// averages the points with data only, and where less than half of a pixel's points have data
// (nodata holes) the pixel is not drawn; nor is what lies beyond the grid's edge in the last
// row and column of tiles (tile_extent).

#if defined VERTEX_SHADER

uniform mat4 view_projection;
uniform bool shade_from_texture;
uniform int tile_points;   // T: a tile's vertex r * T + c is its grid point (r, c)
uniform bool draped;
uniform vec2 grid_points;  // the grid's (columns, rows), for the drape's coordinates
uniform vec2 tile_origin;  // tiled path: the tile's first point in the grid (column, row)

in vec3 in_position;   // x east, y north, z up (ground units, z_factor applied)
in vec3 in_normal;     // unit vertex normal (Horn's, as the 2-D shading)
in float in_ilm;       // the Intensity Level Map at this vertex
in float in_height;    // true height, for the colour ramp
in float in_valid;     // 1 where the vertex holds data

out vec3 v_normal;
out float v_ilm;
out float v_height;
out float v_valid;
out vec2 v_uv;
out vec3 v_world;
out vec2 v_grid_uv;

void main() {
    gl_Position = view_projection * vec4(in_position, 1.0);
    v_world = in_position;
    v_normal = in_normal;
    v_ilm = in_ilm;
    v_height = in_height;
    v_valid = in_valid;
    v_uv = vec2(0.0);
    if (shade_from_texture) {
        int id = gl_VertexID;  // indexed draws: the vertex number within the tile
        v_uv = (vec2(float(id % tile_points), float(id / tile_points)) + 0.5) / float(tile_points);
    }
    v_grid_uv = vec2(0.0);
    if (draped) {  // the grid point (column, row) of this vertex: the full mesh numbers them in rows
        int id = gl_VertexID;
        int across = shade_from_texture ? tile_points : int(grid_points.x);
        vec2 point = vec2(float(id % across), float(id / across)) + (shade_from_texture ? tile_origin : vec2(0.0));
        v_grid_uv = (min(point, grid_points - 1.0) + 0.5) / grid_points;
    }
}

#elif defined FRAGMENT_SHADER

uniform vec3 light;            // unit vector towards the light (east, north, up)
uniform float ilm_strength;    // 0 = ILM off, s > 0
uniform bool ilm_stretched;    // the darkening stretched between ilm_stretch.x and .y
uniform vec2 ilm_stretch;
uniform vec2 height_range;     // true heights at the two ends of the colour ramp
uniform sampler2D ramp;        // RAMP_SIZE x 1 colours, low to high
uniform bool shade_from_texture;
uniform sampler2D shading;     // tiled path: (nx·v, ny·v, ILM·v, v), row 0 = the tile's north row
uniform vec2 tile_extent;      // tiled path: texture coordinates of the tile's last points in the grid
uniform float ambient;         // share of the light that reaches every point, 0..1
uniform bool shadows;
uniform sampler2DShadow shadow_map;
uniform mat4 light_view_projection;
uniform float shadow_offset;   // ground units along the normal before the lookup (no self-shadowing)
uniform sampler2D surface;     // tiled path: the full-resolution heights (z_factor applied)
uniform bool solid;            // the base: solid_color, no ramp, no ILM
uniform vec3 solid_color;
uniform bool draped;           // colour from the drape (an image on the grid) where it has data
uniform sampler2D drape;       // RGBA over the grid, row 0 = the north row; alpha 0 without data

in vec3 v_normal;
in float v_ilm;
in float v_height;
in float v_valid;
in vec2 v_uv;
in vec3 v_world;
in vec2 v_grid_uv;

out vec4 f_color;

float light_reaches(vec3 n) {
    if (!shadows) {
        return 1.0;
    }
    // The point looked up is on the full-resolution surface: a tile drawn at a coarse level takes
    // its height from the surface texture, as its triangles may lie up to the level's error below
    // the surface the shadow map holds (which, under a low sun, would put flat fields in their own
    // shadow: a dithered patch). Then off the surface along its normal by a texel and a half, so
    // no surface shadows itself; a texel of the map spans more ground the lower the light over the
    // surface, so the offset grows as 1 / (N . L), up to four times.
    vec3 world = v_world;
    if (shade_from_texture) {
        world.z = texture(surface, v_uv).r;
    }
    float grazing = clamp(1.0 / max(dot(n, light), 0.25), 1.0, 4.0);
    vec4 seen = light_view_projection * vec4(world + n * shadow_offset * grazing, 1.0);
    vec3 p = seen.xyz / seen.w * 0.5 + 0.5;
    if (any(lessThan(p, vec3(0.0))) || any(greaterThan(p, vec3(1.0)))) {
        return 1.0;  // outside the map: nothing there to cast a shadow
    }
    return texture(shadow_map, p);  // 2x2 comparisons filtered (linear): soft by a texel
}

void main() {
    vec3 n = v_normal;
    float ilm = v_ilm;
    if (shade_from_texture) {
        if (v_uv.x > tile_extent.x || v_uv.y > tile_extent.y) {
            discard;  // beyond the grid's east or south edge
        }
        vec4 texel = texture(shading, v_uv);
        if (texel.w < 0.5) {
            discard;  // mostly nodata here
        }
        vec2 across = texel.xy / texel.w;
        n = vec3(across, sqrt(max(0.0, 1.0 - dot(across, across))));
        ilm = texel.z / texel.w;
    } else if (v_valid < 0.999) {
        discard;  // (the full mesh leaves out the triangles that touch nodata)
    }
    n = normalize(n);
    float lambert = max(dot(n, light), 0.0);
    float lit = lambert > 0.0 ? light_reaches(n) : 1.0;
    float direct = ambient + (1.0 - ambient) * lit * lambert;
    if (solid) {
        // The base's walls face every way; a floor of light keeps those facing away from it a colour.
        float base_ambient = max(ambient, 0.45);
        f_color = vec4(solid_color * (base_ambient + (1.0 - base_ambient) * lit * lambert), 1.0);
        return;
    }
    float darkening = 1.0 - ilm;
    if (ilm_stretched) {
        darkening = clamp((darkening - ilm_stretch.x) / (ilm_stretch.y - ilm_stretch.x), 0.0, 1.0);
    }
    float level = max(0.0, 1.0 - ilm_strength * darkening);
    float span = height_range.y - height_range.x;
    float t = span > 0.0 ? clamp((v_height - height_range.x) / span, 0.0, 1.0) : 0.0;
    // Texel centres: t = 0 samples the first colour, t = 1 the last.
    float size = float(textureSize(ramp, 0).x);
    vec3 color = texture(ramp, vec2((t * (size - 1.0) + 0.5) / size, 0.5)).rgb;
    if (draped) {  // the image's colour where it has data (alpha-weighted by the filtering), else the ramp's
        vec4 image = texture(drape, v_grid_uv);
        color = image.a > 0.0 ? mix(color, image.rgb / image.a, image.a) : color;
    }
    f_color = vec4(color * direct * level, 1.0);
}

#endif
