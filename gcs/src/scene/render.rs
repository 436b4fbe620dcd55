//! The wgpu side of the 3D view, drawn inside egui's render pass through a paint callback.
//!
//! [`SceneRenderer::install`] makes the shader, the two pipelines (triangles and lines), the
//! uniform buffer and the vertex buffers once, and parks them in egui-wgpu's callback
//! resources. Each frame [`SceneCallback::prepare`] only writes the view-projection uniform and
//! the frame's vertices into the existing buffers (a buffer is replaced only when a frame needs
//! more room than it has, doubling, so that is rare), and [`SceneCallback::paint`] records three
//! draws. Vertices are already in the world frame (ENU z-up); the uniform maps world to clip
//! space with wgpu's depth range 0..1.

use eframe::egui_wgpu::{self, wgpu};

use super::geometry::{Geometry, Vertex};

/// The depth format the window is created with (eframe `depth_buffer: 32`).
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// The depth bits to ask eframe for so that [`DEPTH_FORMAT`] is what it creates.
pub const DEPTH_BITS: u8 = 32;

const SHADER: &str = r"
struct Uniforms {
    view_proj: mat4x4<f32>,
};
@group(0) @binding(0) var<uniform> u: Uniforms;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) color: vec4<f32>,
};

@vertex
fn vs_main(@location(0) pos: vec3<f32>, @location(1) color: vec4<f32>) -> VsOut {
    var out: VsOut;
    out.clip = u.view_proj * vec4<f32>(pos, 1.0);
    out.color = color;
    return out;
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    return in.color;
}
";

/// A growable GPU vertex buffer.
struct VertexBuffer {
    buffer: wgpu::Buffer,
    capacity: usize,
    count: u32,
    label: &'static str,
}

impl VertexBuffer {
    fn new(device: &wgpu::Device, label: &'static str, capacity: usize) -> Self {
        Self { buffer: make_vertex_buffer(device, label, capacity), capacity, count: 0, label }
    }

    fn write(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, vertices: &[Vertex]) {
        if vertices.len() > self.capacity {
            self.capacity = vertices.len().next_power_of_two();
            self.buffer = make_vertex_buffer(device, self.label, self.capacity);
        }
        if !vertices.is_empty() {
            queue.write_buffer(&self.buffer, 0, bytemuck::cast_slice(vertices));
        }
        self.count = u32::try_from(vertices.len()).unwrap_or(u32::MAX);
    }
}

fn make_vertex_buffer(device: &wgpu::Device, label: &'static str, capacity: usize) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: (capacity.max(1) * size_of::<Vertex>()) as u64,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// What lives in egui-wgpu's callback resources.
struct SceneResources {
    triangles: wgpu::RenderPipeline,
    lines: wgpu::RenderPipeline,
    uniforms: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    opaque: VertexBuffer,
    translucent: VertexBuffer,
    segments: VertexBuffer,
}

/// Installs the 3D view's GPU resources once, at start-up.
#[derive(Debug)]
pub struct SceneRenderer;

impl SceneRenderer {
    /// Creates the pipelines and buffers for `render_state`'s device and target format.
    pub fn install(render_state: &egui_wgpu::RenderState) {
        let device = &render_state.device;
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("gcs-scene"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("gcs-scene-uniforms"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("gcs-scene"),
            bind_group_layouts: &[Some(&bgl)],
            immediate_size: 0,
        });
        let attributes = [
            wgpu::VertexAttribute {
                format: wgpu::VertexFormat::Float32x3,
                offset: 0,
                shader_location: 0,
            },
            wgpu::VertexAttribute {
                format: wgpu::VertexFormat::Float32x4,
                offset: 12,
                shader_location: 1,
            },
        ];
        let make = |topology: wgpu::PrimitiveTopology, label: &'static str| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some("vs_main"),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    buffers: &[Some(wgpu::VertexBufferLayout {
                        array_stride: size_of::<Vertex>() as u64,
                        step_mode: wgpu::VertexStepMode::Vertex,
                        attributes: &attributes,
                    })],
                },
                primitive: wgpu::PrimitiveState {
                    topology,
                    // Meshes are closed but the rotor disc is seen from both sides: no culling.
                    cull_mode: None,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::LessEqual),
                    stencil: wgpu::StencilState::default(),
                    bias: wgpu::DepthBiasState::default(),
                }),
                multisample: wgpu::MultisampleState::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some("fs_main"),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: render_state.target_format,
                        blend: Some(wgpu::BlendState::ALPHA_BLENDING),
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let triangles = make(wgpu::PrimitiveTopology::TriangleList, "gcs-scene-triangles");
        let lines = make(wgpu::PrimitiveTopology::LineList, "gcs-scene-lines");
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("gcs-scene-uniforms"),
            size: 64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("gcs-scene-uniforms"),
            layout: &bgl,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: uniforms.as_entire_binding() }],
        });
        let resources = SceneResources {
            triangles,
            lines,
            uniforms,
            bind_group,
            opaque: VertexBuffer::new(device, "gcs-scene-opaque", 8 * 1024),
            translucent: VertexBuffer::new(device, "gcs-scene-translucent", 4 * 1024),
            segments: VertexBuffer::new(device, "gcs-scene-lines", 32 * 1024),
        };
        render_state.renderer.write().callback_resources.insert(resources);
    }
}

/// One frame of the 3D view: the view-projection matrix and the vertices.
#[derive(Debug)]
pub struct SceneCallback {
    pub view_proj: [[f32; 4]; 4],
    pub geometry: Geometry,
}

impl egui_wgpu::CallbackTrait for SceneCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &egui_wgpu::ScreenDescriptor,
        _encoder: &mut wgpu::CommandEncoder,
        resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let Some(r) = resources.get_mut::<SceneResources>() else {
            return Vec::new();
        };
        queue.write_buffer(&r.uniforms, 0, bytemuck::cast_slice(&self.view_proj));
        r.opaque.write(device, queue, &self.geometry.tris);
        r.translucent.write(device, queue, &self.geometry.translucent);
        r.segments.write(device, queue, &self.geometry.lines);
        Vec::new()
    }

    fn paint(
        &self,
        _info: eframe::egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &egui_wgpu::CallbackResources,
    ) {
        let Some(r) = resources.get::<SceneResources>() else { return };
        pass.set_bind_group(0, &r.bind_group, &[]);
        // Opaque first, then lines, then translucent surfaces so ghosts and the rotor disc
        // blend over what is behind them.
        for (pipeline, buf) in
            [(&r.triangles, &r.opaque), (&r.lines, &r.segments), (&r.triangles, &r.translucent)]
        {
            if buf.count == 0 {
                continue;
            }
            pass.set_pipeline(pipeline);
            pass.set_vertex_buffer(0, buf.buffer.slice(..));
            pass.draw(0..buf.count, 0..1);
        }
    }
}
