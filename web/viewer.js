// The relighting viewer: renders a capture's four maps in WebGL2 with core's shading model
// (core/src/render/ggx.cpp: GGX distribution, Schlick-Smith visibility with k = alpha / 2,
// spherical-Gaussian Fresnel, diffuse (1 - specular) / pi) and core's scene (render.h: the
// material plane [-1,1]^2 at z = 0, +y up the image, a point light falling off as 1/d^2, linear
// radiance clipped to [0,1] and sRGB-encoded). With one tile and a canvas the size of the maps,
// pixel (i, j) is texel (i, j), so a frame can be compared with the server's render.png.
//
// Maps arrive as the server stores them (proto/openapi.yaml): normal (n+1)/2 and roughness
// linear, diffuse and specular sRGB-encoded. They are uploaded without any browser colour
// management and decoded in the shader with the exact piecewise sRGB curve.

const VERTEX = `#version 300 es
void main() {
  // One triangle that covers the viewport.
  vec2 p = vec2(float((gl_VertexID & 1) << 2) - 1.0, float((gl_VertexID & 2) << 1) - 1.0);
  gl_Position = vec4(p, 0.0, 1.0);
}`;

const FRAGMENT = `#version 300 es
precision highp float;
uniform sampler2D u_normal, u_diffuse, u_roughness, u_specular;
uniform vec2 u_size;       // drawing buffer, pixels
uniform float u_tiles;     // copies of the material across the plane
uniform vec3 u_light, u_view;
uniform float u_intensity;
out vec4 colour;

const float PI = 3.14159265358979;
vec3 srgb_to_linear(vec3 c) {
  return mix(c / 12.92, pow((c + 0.055) / 1.055, vec3(2.4)), step(vec3(0.04045), c));
}
vec3 linear_to_srgb(vec3 c) {
  return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}

void main() {
  vec2 f = gl_FragCoord.xy / u_size;                   // (0,0) bottom left
  vec3 p = vec3(f * 2.0 - 1.0, 0.0);                   // plane point, +y up
  vec2 uv = fract(vec2(f.x, 1.0 - f.y) * u_tiles);     // texture row 0 is the image's top
  vec3 n = texture(u_normal, uv).rgb * 2.0 - 1.0;
  n = length(n) > 0.01 ? normalize(n) : vec3(0.0, 0.0, 1.0);
  vec3 diffuse = srgb_to_linear(texture(u_diffuse, uv).rgb);
  vec3 specular = srgb_to_linear(texture(u_specular, uv).rgb);
  float roughness = texture(u_roughness, uv).r;

  vec3 to_light = u_light - p;
  float d2 = dot(to_light, to_light);
  vec3 l = to_light * inversesqrt(d2);
  vec3 v = normalize(u_view - p);
  vec3 h = normalize(l + v);
  float n_dot_h = max(dot(n, h), 0.0), n_dot_l = max(dot(n, l), 0.0);
  float n_dot_v = max(dot(n, v), 0.0), v_dot_h = max(dot(v, h), 0.0);
  float alpha = max(roughness, 0.001);
  alpha *= alpha;
  float a2 = alpha * alpha;
  float denom = max(n_dot_h * n_dot_h * (a2 - 1.0) + 1.0, 0.001);
  float distribution = a2 / (PI * denom * denom);
  float k = alpha * 0.5;
  float vis = (1.0 / max(n_dot_l * (1.0 - k) + k, 0.001)) * (1.0 / max(n_dot_v * (1.0 - k) + k, 0.001));
  vec3 fresnel = specular + (1.0 - specular) * exp2((-5.55473 * v_dot_h - 6.98316) * v_dot_h);
  vec3 radiance = (diffuse * (1.0 - specular) / PI + fresnel * vis * distribution * 0.25) *
                  n_dot_l * u_intensity / d2;
  colour = vec4(linear_to_srgb(clamp(radiance, 0.0, 1.0)), 1.0);
}`;

// The capture's camera: 50 degrees covering the plane, 1 / tan(25 deg) above its centre.
export const CAPTURE_DISTANCE = 1 / Math.tan((25 * Math.PI) / 180);

// The server's default intensity for a light (server/src/engine.cpp render_default_intensity):
// a white diffuse texel under the light renders ~1.
export function defaultIntensity([x, y, z]) {
  const d2 = x * x + y * y + z * z;
  const cos = Math.max(0.2, z / Math.sqrt(Math.max(d2, 1e-12)));
  return (Math.PI * d2) / cos;
}

function compile(gl, type, source) {
  const shader = gl.createShader(type);
  gl.shaderSource(shader, source);
  gl.compileShader(shader);
  if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS))
    throw new Error('viewer shader: ' + gl.getShaderInfoLog(shader));
  return shader;
}

export class RelightViewer {
  // canvas: an HTMLCanvasElement; throws when the browser has no WebGL2.
  constructor(canvas) {
    const gl = canvas.getContext('webgl2', { antialias: false, preserveDrawingBuffer: true });
    if (!gl) throw new Error('this browser has no WebGL2; the relighting viewer needs it');
    this.gl = gl;
    this.canvas = canvas;
    const program = gl.createProgram();
    gl.attachShader(program, compile(gl, gl.VERTEX_SHADER, VERTEX));
    gl.attachShader(program, compile(gl, gl.FRAGMENT_SHADER, FRAGMENT));
    gl.linkProgram(program);
    if (!gl.getProgramParameter(program, gl.LINK_STATUS))
      throw new Error('viewer program: ' + gl.getProgramInfoLog(program));
    this.program = program;
    this.uniforms = {};
    for (const name of ['u_normal', 'u_diffuse', 'u_roughness', 'u_specular', 'u_size', 'u_tiles',
                        'u_light', 'u_view', 'u_intensity'])
      this.uniforms[name] = gl.getUniformLocation(program, name);
    this.vao = gl.createVertexArray();
    this.textures = null;
    this.tiles = 1;
    this.light = [0, 0, CAPTURE_DISTANCE];
    this.view = [0, 0, CAPTURE_DISTANCE];
    this.intensity = null;  // null: defaultIntensity(light)
    this.frames = 0;
  }

  // images: {normal, diffuse, roughness, specular}, each an ImageBitmap decoded with
  // colorSpaceConversion 'none' (see loadMapBitmap).
  setMaps(images) {
    const gl = this.gl;
    gl.pixelStorei(gl.UNPACK_COLORSPACE_CONVERSION_WEBGL, gl.NONE);
    gl.pixelStorei(gl.UNPACK_PREMULTIPLY_ALPHA_WEBGL, false);
    gl.pixelStorei(gl.UNPACK_FLIP_Y_WEBGL, false);
    this.textures = {};
    this.mapWidth = images.diffuse.width;
    this.mapHeight = images.diffuse.height;
    for (const [i, name] of ['normal', 'diffuse', 'roughness', 'specular'].entries()) {
      const tex = gl.createTexture();
      gl.activeTexture(gl.TEXTURE0 + i);
      gl.bindTexture(gl.TEXTURE_2D, tex);
      gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA8, gl.RGBA, gl.UNSIGNED_BYTE, images[name]);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.REPEAT);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.REPEAT);
      this.textures[name] = tex;
    }
  }

  // Draws one frame at the canvas's current size. Returns false before setMaps.
  draw() {
    if (!this.textures) return false;
    const gl = this.gl, u = this.uniforms;
    gl.viewport(0, 0, gl.drawingBufferWidth, gl.drawingBufferHeight);
    gl.useProgram(this.program);
    gl.bindVertexArray(this.vao);
    ['normal', 'diffuse', 'roughness', 'specular'].forEach((name, i) => {
      gl.activeTexture(gl.TEXTURE0 + i);
      gl.bindTexture(gl.TEXTURE_2D, this.textures[name]);
      gl.uniform1i(u['u_' + name], i);
    });
    gl.uniform2f(u.u_size, gl.drawingBufferWidth, gl.drawingBufferHeight);
    gl.uniform1f(u.u_tiles, this.tiles);
    gl.uniform3fv(u.u_light, this.light);
    gl.uniform3fv(u.u_view, this.view);
    gl.uniform1f(u.u_intensity, this.intensity ?? defaultIntensity(this.light));
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    this.frames += 1;
    return true;
  }

  // The last frame as RGBA bytes, top row first (the order of a PNG).
  readPixels() {
    const gl = this.gl, w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
    const bottomUp = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, bottomUp);
    const out = new Uint8Array(w * h * 4);
    for (let y = 0; y < h; ++y)
      out.set(bottomUp.subarray((h - 1 - y) * w * 4, (h - y) * w * 4), y * w * 4);
    return { width: w, height: h, data: out };
  }

  // Plane coordinates (x, y) under a pointer event, for a light that follows it.
  planePoint(clientX, clientY) {
    const r = this.canvas.getBoundingClientRect();
    const x = ((clientX - r.left) / r.width) * 2 - 1;
    const y = 1 - ((clientY - r.top) / r.height) * 2;
    return [Math.max(-1.5, Math.min(1.5, x)), Math.max(-1.5, Math.min(1.5, y))];
  }
}

// A map PNG as the viewer wants it: bytes as stored, no colour conversion, no premultiply.
export function loadMapBitmap(blob) {
  return createImageBitmap(blob, { colorSpaceConversion: 'none', premultiplyAlpha: 'none' });
}
