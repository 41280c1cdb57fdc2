/* The issue-10 yardstick: the same 512² preview (tools/llvmpipe/glossy512.json:
 * a glossy sphere on a floor, 2 point and 2 spot lights, 1 ray per pixel, no
 * shadows) shaded by Mesa's llvmpipe (OpenGL ES 3 on the CPU's cores),
 * read back and written as an 8-bit sRGB PNG (libpng, zlib level 1, Sub
 * filter: a fast deflate as swatch's), to a temporary file renamed over the
 * output as `swatch render` does. The fragment shader is the contract's
 * model in GLSL (ray from the camera, sphere and floor, Phong's V.R, radial
 * and spot attenuation, the sRGB OETF) in f32, so it is the same work per
 * pixel; its codes are not swatch's (f32, GL's rounding), and are not
 * compared here, only the time of the whole process.
 *
 * Build and run: tools/llvmpipe/run (not part of CI). */
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GLES3/gl3.h>
#include <png.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define W 512
#define H 512

static const char *vertex_src =
    "#version 300 es\n"
    "void main() {\n"
    "  vec2 p = vec2(float((gl_VertexID & 1) << 2) - 1.0, float((gl_VertexID & 2) << 1) - 1.0);\n"
    "  gl_Position = vec4(p, 0.0, 1.0);\n"
    "}\n";

static const char *fragment_src =
    "#version 300 es\n"
    "precision highp float;\n"
    "out vec4 colour;\n"
    "const vec2 size = vec2(512.0, 512.0);\n"
    "const vec3 eye = vec3(0.0, 1.0, 4.5);\n"
    "const vec3 target = vec3(0.0, -0.2, 0.0);\n"
    "const float fov_deg = 40.0;\n"
    "const vec3 ambient = vec3(0.03);\n"
    "struct Light { float spot; vec3 pos; vec3 axis; vec3 I; vec3 att; float cos_cut; float e; };\n"
    "Light lights[4] = Light[4](\n"
    "  Light(0.0, vec3(3.0, 3.0, 3.0), vec3(0.0), vec3(1.5), vec3(1.0, 0.2, 0.05), -2.0, 1.0),\n"
    "  Light(0.0, vec3(-3.0, 2.0, 2.0), vec3(0.0), vec3(0.8, 0.6, 0.4), vec3(1.0, 0.1, 0.1), -2.0, 1.0),\n"
    "  Light(1.0, vec3(0.0, 5.0, 0.5), normalize(vec3(0.0, -1.0, -0.1)), vec3(2.0), vec3(1.0, 0.0, 0.05), cos(radians(30.0)), 10.0),\n"
    "  Light(1.0, vec3(2.0, 1.0, -3.0), normalize(vec3(-2.0, -1.0, 3.0)), vec3(1.0, 0.8, 0.8), vec3(0.5, 0.2, 0.0), cos(radians(45.0)), 2.0));\n"
    "vec3 shade(vec3 p, vec3 n, vec3 v, vec3 ka, vec3 kd, vec3 ks, float ns) {\n"
    "  vec3 sum = ka * ambient;\n"
    "  for (int i = 0; i < 4; i++) {\n"
    "    vec3 w = lights[i].pos - p;\n"
    "    float d = length(w);\n"
    "    vec3 l = w / d;\n"
    "    float nl = dot(n, l);\n"
    "    if (nl <= 0.0) continue;\n"
    "    vec3 a = lights[i].att;\n"
    "    float f = 1.0 / (a.x + a.y * d + a.z * d * d);\n"
    "    if (lights[i].spot > 0.0) {\n"
    "      float c = dot(-l, lights[i].axis);\n"
    "      if (c < lights[i].cos_cut) continue;\n"
    "      f *= pow(c, lights[i].e);\n"
    "    }\n"
    "    vec3 r = 2.0 * nl * n - l;\n"
    "    float vr = dot(v, r);\n"
    "    vec3 light = kd * nl;\n"
    "    if (vr > 0.0) light += ks * pow(vr, ns);\n"
    "    sum += f * lights[i].I * light;\n"
    "  }\n"
    "  return sum;\n"
    "}\n"
    "vec3 oetf(vec3 x) {\n"
    "  x = clamp(x, 0.0, 1.0);\n"
    "  return mix(x * 12.92, 1.055 * pow(x, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, x));\n"
    "}\n"
    "void main() {\n"
    "  vec3 f = normalize(target - eye);\n"
    "  vec3 r = normalize(cross(f, vec3(0.0, 1.0, 0.0)));\n"
    "  vec3 u = cross(r, f);\n"
    "  float h = tan(radians(fov_deg) / 2.0), w = h * size.x / size.y;\n"
    "  vec2 px = vec2(gl_FragCoord.x, size.y - gl_FragCoord.y);\n"
    "  vec3 dir = normalize(f + (2.0 * px.x / size.x - 1.0) * w * r + (1.0 - 2.0 * px.y / size.y) * h * u);\n"
    "  float t = 1e30; vec3 n; bool sphere = false;\n"
    "  float b = dot(eye, dir), c = dot(eye, eye) - 1.0, disc = b * b - c;\n"
    "  if (disc >= 0.0) { float t0 = -b - sqrt(disc); if (t0 > 0.0) { t = t0; sphere = true; } }\n"
    "  if (!sphere && dir.y < 0.0) { t = (-1.0 - eye.y) / dir.y; }\n"
    "  if (t >= 1e30) { colour = vec4(0.0); return; }\n"
    "  vec3 p = eye + t * dir;\n"
    "  vec3 rgb = sphere\n"
    "    ? shade(p, normalize(p), -dir, vec3(1.0), vec3(0.2, 0.3, 0.8), vec3(0.8), 500.0)\n"
    "    : shade(p, vec3(0.0, 1.0, 0.0), -dir, vec3(0.4), vec3(0.5), vec3(0.2), 30.0);\n"
    "  colour = vec4(oetf(rgb), 1.0);\n"
    "}\n";

static void die(const char *what) {
    fprintf(stderr, "phong: %s\n", what);
    exit(1);
}

static GLuint compile(GLenum kind, const char *src) {
    GLuint s = glCreateShader(kind);
    glShaderSource(s, 1, &src, NULL);
    glCompileShader(s);
    GLint ok = 0;
    glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        char log[4096];
        glGetShaderInfoLog(s, sizeof log, NULL, log);
        fprintf(stderr, "%s\n", log);
        die("shader did not compile");
    }
    return s;
}

int main(int argc, char **argv) {
    if (argc != 2) die("usage: phong OUTPUT.png");
    PFNEGLGETPLATFORMDISPLAYEXTPROC get_display =
        (PFNEGLGETPLATFORMDISPLAYEXTPROC)eglGetProcAddress("eglGetPlatformDisplayEXT");
    if (!get_display) die("no eglGetPlatformDisplayEXT");
    EGLDisplay dpy = get_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, NULL);
    if (dpy == EGL_NO_DISPLAY || !eglInitialize(dpy, NULL, NULL)) die("no EGL display");
    EGLint config_attribs[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE, EGL_OPENGL_ES3_BIT, EGL_NONE};
    EGLConfig config;
    EGLint configs = 0;
    if (!eglChooseConfig(dpy, config_attribs, &config, 1, &configs) || configs < 1) die("no config");
    eglBindAPI(EGL_OPENGL_ES_API);
    EGLint context_attribs[] = {EGL_CONTEXT_MAJOR_VERSION, 3, EGL_NONE};
    EGLContext ctx = eglCreateContext(dpy, config, EGL_NO_CONTEXT, context_attribs);
    if (ctx == EGL_NO_CONTEXT || !eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, ctx))
        die("no context");
    if (getenv("PHONG_VERBOSE")) fprintf(stderr, "renderer: %s\n", glGetString(GL_RENDERER));

    GLuint fbo, rb;
    glGenFramebuffers(1, &fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glGenRenderbuffers(1, &rb);
    glBindRenderbuffer(GL_RENDERBUFFER, rb);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, W, H);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, rb);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) die("framebuffer");

    GLuint prog = glCreateProgram();
    glAttachShader(prog, compile(GL_VERTEX_SHADER, vertex_src));
    glAttachShader(prog, compile(GL_FRAGMENT_SHADER, fragment_src));
    glLinkProgram(prog);
    GLint linked = 0;
    glGetProgramiv(prog, GL_LINK_STATUS, &linked);
    if (!linked) die("program did not link");
    glUseProgram(prog);
    GLuint vao;
    glGenVertexArrays(1, &vao);
    glBindVertexArray(vao);
    glViewport(0, 0, W, H);
    glDrawArrays(GL_TRIANGLES, 0, 3);

    static unsigned char pixels[W * H * 4];
    glReadPixels(0, 0, W, H, GL_RGBA, GL_UNSIGNED_BYTE, pixels);
    if (glGetError() != GL_NO_ERROR) die("GL error");

    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp", argv[1]);
    FILE *out = fopen(tmp, "wb");
    if (!out) die("cannot open the output");
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png_create_info_struct(png);
    if (setjmp(png_jmpbuf(png))) die("libpng");
    png_init_io(png, out);
    png_set_compression_level(png, 1);
    png_set_filter(png, 0, PNG_FILTER_SUB);
    png_set_IHDR(png, info, W, H, 8, PNG_COLOR_TYPE_RGBA, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_set_sRGB(png, info, PNG_sRGB_INTENT_PERCEPTUAL);
    png_write_info(png, info);
    /* GL's rows go bottom to top. */
    for (int y = H - 1; y >= 0; y--) png_write_row(png, pixels + (size_t)y * W * 4);
    png_write_end(png, NULL);
    png_destroy_write_struct(&png, &info);
    if (fclose(out) != 0) die("cannot write the output");
    if (rename(tmp, argv[1]) != 0) die("cannot rename the output");
    eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    eglDestroyContext(dpy, ctx);
    eglTerminate(dpy);
    return 0;
}
