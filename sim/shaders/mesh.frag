#version 330 core
// pointcog's shading for the forward pass: Lambert diffuse (the same c/pi * E * cos
// term as pyrender's metallic-roughness BRDF, so brightness matches), a Blinn-Phong
// highlight that narrows with lower roughness, and ambient light. It replaces
// pyrender's full PBR shader, whose per-fragment cost dominates a frame on
// llvmpipe. Same inputs and uniform names as pyrender's mesh.frag, so pyrender
// drives it unchanged; alpha is the material's, untouched (it carries instance ids).
// Optional parts, compiled only where their defines are set (so frames without them keep their
// bytes): a base-colour texture (HAS_BASE_COLOR_TEX, rgb only), a solid-noise material variation
// (TEXCOORD_1 without a texture: uv_1 = amplitude, cells per metre), a shadow map for the sun
// (DIRECTIONAL_LIGHT_SHADOWS; one filtered depth compare), point and spot lights (POINTCOG_LAMPS, their counts
// POINTCOG_POINT_LIGHTS and POINTCOG_SPOT_LIGHTS fixed at compile time: constant loops unroll), and
// the directional lights' count (POINTCOG_SUNS), whose loop then unrolls too (llvmpipe runs a loop over
// a uniform count with per-lane masks: 40 % of the fragment cost with one sun).

struct DirectionalLight {
    vec3 color;
    float intensity;
    vec3 direction;
#ifdef DIRECTIONAL_LIGHT_SHADOWS
    sampler2DShadow shadow_map;
    mat4 light_matrix;
#endif
};

#ifdef POINTCOG_LAMPS
struct PointLight {
    vec3 color;
    float intensity;
    float range;
    vec3 position;
};

struct SpotLight {
    vec3 color;
    float intensity;
    float range;
    vec3 position;
    vec3 direction;
    float light_angle_scale;
    float light_angle_offset;
};

uniform PointLight point_lights[MAX_POINT_LIGHTS];
uniform int n_point_lights;
uniform SpotLight spot_lights[MAX_SPOT_LIGHTS];
uniform int n_spot_lights;
#endif

struct Material {
    vec3 emissive_factor;
    vec4 base_color_factor;
    float metallic_factor;
    float roughness_factor;
#ifdef HAS_BASE_COLOR_TEX
    sampler2D base_color_texture;
#endif
};

uniform Material material;
uniform DirectionalLight directional_lights[MAX_DIRECTIONAL_LIGHTS];
uniform int n_directional_lights;
uniform vec3 cam_pos;
uniform vec3 ambient_light;

in vec3 frag_position;
#ifdef NORMAL_LOC
in vec3 frag_normal;
#endif
#ifdef TEXCOORD_0_LOC
in vec2 uv_0;
#endif
#ifdef TEXCOORD_1_LOC
in vec2 uv_1;
#endif
#ifdef COLOR_0_LOC
in vec4 color_multiplier;
#endif

out vec4 frag_color;

const float INV_PI = 0.31830988618;

#ifdef TEXCOORD_1_LOC
#ifndef HAS_BASE_COLOR_TEX
float hash3(vec3 c)
{
    return fract(sin(dot(c, vec3(127.1, 311.7, 74.7))) * 43758.5453);
}

// Trilinear value noise in [0, 1] on the integer lattice.
float value_noise(vec3 p)
{
    vec3 i = floor(p);
    vec3 f = p - i;
    f = f * f * (3.0 - 2.0 * f);
    float a = mix(hash3(i), hash3(i + vec3(1, 0, 0)), f.x);
    float b = mix(hash3(i + vec3(0, 1, 0)), hash3(i + vec3(1, 1, 0)), f.x);
    float c = mix(hash3(i + vec3(0, 0, 1)), hash3(i + vec3(1, 0, 1)), f.x);
    float d = mix(hash3(i + vec3(0, 1, 1)), hash3(i + vec3(1, 1, 1)), f.x);
    return mix(mix(a, b, f.y), mix(c, d, f.y), f.z);
}
#endif
#endif

#ifdef DIRECTIONAL_LIGHT_SHADOWS
// Share of the light that reaches the fragment (1 lit, 0 shadowed): one depth-compare lookup, which the
// sampler filters bilinearly over four texels (a one-texel penumbra); outside the map the border
// (depth 1) leaves everything lit.
float sun_visibility(mat4 light_matrix, sampler2DShadow shadow_map)
{
    vec4 q = light_matrix * vec4(frag_position, 1.0);
    vec3 c = q.xyz / q.w * 0.5 + 0.5;
    return texture(shadow_map, vec3(c.xy, c.z - 0.0005));  // bias 2 cm: the light's depth range is 40 m
}
#endif

void main()
{
    vec4 base = material.base_color_factor;
#ifdef COLOR_0_LOC
    base.rgb *= color_multiplier.rgb;
#endif
#ifdef HAS_BASE_COLOR_TEX
    vec3 tex = texture(material.base_color_texture, uv_0).rgb;
    base.rgb *= pow(tex, vec3(2.2));  // sRGB texels to linear; alpha stays the material's (the instance id)
#endif
#ifdef TEXCOORD_1_LOC
#ifndef HAS_BASE_COLOR_TEX
    vec3 sp = frag_position * uv_1.y;
    float vn = 0.65 * value_noise(sp) + 0.35 * value_noise(sp * 2.7 + vec3(17.0));
    base.rgb *= max(1.0 + uv_1.x * (4.0 * vn - 2.0), 0.0);  // vn spreads about +-0.25 around 0.5
#endif
#endif
#ifdef NORMAL_LOC
    vec3 n = normalize(frag_normal);
#else
    vec3 n = normalize(cross(dFdx(frag_position), dFdy(frag_position)));
#endif
    vec3 v = normalize(cam_pos - frag_position);
    float r = clamp(material.roughness_factor, 0.05, 1.0);
    float shininess = 2.0 / (r * r * r * r) - 2.0;
    float ks = 0.04 + 0.5 * material.metallic_factor;
    vec3 diffuse = base.rgb * (1.0 - material.metallic_factor) * INV_PI;
    vec3 color = base.rgb * ambient_light;
#ifdef POINTCOG_SUNS
    for (int i = 0; i < POINTCOG_SUNS; i++) {  // the suns' count fixed at compile time: the loop unrolls
#else
    for (int i = 0; i < n_directional_lights; i++) {
#endif
        vec3 l = normalize(-directional_lights[i].direction);
        float nl = max(dot(n, l), 0.0);
        vec3 h = normalize(l + v);
        float spec = ks * (shininess + 8.0) * 0.0397887 * pow(max(dot(n, h), 0.0), shininess);
#ifdef DIRECTIONAL_LIGHT_SHADOWS
        nl *= sun_visibility(directional_lights[i].light_matrix, directional_lights[i].shadow_map);
#endif
        color += directional_lights[i].color * directional_lights[i].intensity * nl * (diffuse + vec3(spec));
    }
#ifdef POINTCOG_LAMPS
    // lamps: diffuse only (their highlights are small and dim next to the sun's), inverse-square falloff
    for (int i = 0; i < POINTCOG_POINT_LIGHTS; i++) {
        vec3 d = point_lights[i].position - frag_position;
        float inv = inversesqrt(dot(d, d));
        float nl = max(dot(n, d), 0.0) * inv;
        color += point_lights[i].color * (point_lights[i].intensity * nl * inv * inv) * diffuse;
    }
    for (int i = 0; i < POINTCOG_SPOT_LIGHTS; i++) {
        vec3 d = spot_lights[i].position - frag_position;
        float inv = inversesqrt(dot(d, d));
        float cone = clamp(-dot(spot_lights[i].direction, d) * inv * spot_lights[i].light_angle_scale
                           + spot_lights[i].light_angle_offset, 0.0, 1.0);
        float nl = max(dot(n, d), 0.0) * inv;
        color += spot_lights[i].color * (cone * cone * spot_lights[i].intensity * nl * inv * inv) * diffuse;
    }
#endif
    frag_color = clamp(vec4(pow(color, vec3(1.0 / 2.2)), base.a), 0.0, 1.0);
}
