#version 330 core
// pointcog's shading for the forward pass: Lambert diffuse (the same c/pi * E * cos
// term as pyrender's metallic-roughness BRDF, so brightness matches), a Blinn-Phong
// highlight that narrows with lower roughness, and ambient light. It replaces
// pyrender's full PBR shader, whose per-fragment cost dominates a frame on
// llvmpipe. Same inputs and uniform names as pyrender's mesh.frag, so pyrender
// drives it unchanged; alpha is the material's, untouched (it carries instance ids).

struct DirectionalLight {
    vec3 color;
    float intensity;
    vec3 direction;
};

struct Material {
    vec3 emissive_factor;
    vec4 base_color_factor;
    float metallic_factor;
    float roughness_factor;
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

void main()
{
    vec4 base = material.base_color_factor;
#ifdef COLOR_0_LOC
    base.rgb *= color_multiplier.rgb;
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
    for (int i = 0; i < n_directional_lights; i++) {
        vec3 l = normalize(-directional_lights[i].direction);
        float nl = max(dot(n, l), 0.0);
        vec3 h = normalize(l + v);
        float spec = ks * (shininess + 8.0) * 0.0397887 * pow(max(dot(n, h), 0.0), shininess);
        color += directional_lights[i].color * directional_lights[i].intensity * nl * (diffuse + vec3(spec));
    }
    frag_color = clamp(vec4(pow(color, vec3(1.0 / 2.2)), base.a), 0.0, 1.0);
}
