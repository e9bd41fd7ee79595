//! Recording and submitting work: owners of the command pool, fence and
//! descriptor pool, and [`Commands`], which records dispatches (one
//! descriptor set each, a compute→compute barrier after each) and submits
//! them, waiting for completion.

use crate::buffer::Buffer;
use crate::context::Device;
use crate::error::{call, VkError};
use crate::kernel::{binding_type, scalar_texel_bit, Kernel};
use ash::vk;
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Instant;

/// Environment variable that switches on per-kernel profiling: each
/// dispatch is submitted and waited for on its own, and the wall-clock and
/// process CPU seconds per kernel are printed to stderr when the recorder
/// is dropped. For diagnosis only (it serialises the queue).
pub const PROFILE_ENV: &str = "OMNISLAM_VK_PROFILE";

/// CPU seconds of this process so far (user + system, all threads), from
/// `/proc/self/stat`; 0 where that is unavailable.
fn process_cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the command name (which may hold spaces) start at ')'.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    // utime and stime are fields 14 and 15 of the line (indices 11 and 12
    // from the state field, field 3), in clock ticks of 1/100 s on Linux.
    (ticks(11) + ticks(12)) / 100.0
}

/// Per-kernel totals of a profiled recorder: dispatches, wall seconds, CPU seconds.
type Profile = BTreeMap<&'static str, (u32, f64, f64)>;

/// Most workgroups along x of one dispatch (the Vulkan minimum guarantee);
/// larger grids spill into y.
const MAX_GROUPS_X: u64 = 65_535;

/// Owner of a `VkCommandPool` (its command buffers go with it).
pub struct CommandPool {
    device: Arc<Device>,
    raw: vk::CommandPool,
}

impl Drop for CommandPool {
    fn drop(&mut self) {
        // SAFETY: owned by `device`; no submission of its buffers is pending.
        unsafe { self.device.raw().destroy_command_pool(self.raw, None) };
    }
}

/// Owner of a `VkFence`.
pub struct Fence {
    device: Arc<Device>,
    raw: vk::Fence,
}

impl Drop for Fence {
    fn drop(&mut self) {
        // SAFETY: owned by `device`; not in use by a pending submission.
        unsafe { self.device.raw().destroy_fence(self.raw, None) };
    }
}

/// Owner of a `VkDescriptorPool` (its sets go with it).
pub struct DescriptorPool {
    device: Arc<Device>,
    raw: vk::DescriptorPool,
}

impl Drop for DescriptorPool {
    fn drop(&mut self) {
        // SAFETY: owned by `device`; no pending submission uses its sets.
        unsafe { self.device.raw().destroy_descriptor_pool(self.raw, None) };
    }
}

/// Descriptor sets one submission may use.
const MAX_SETS: u32 = 4096;

/// Storage-buffer descriptors one submission may use (all its sets together).
const MAX_DESCRIPTORS: u32 = 4 * MAX_SETS;

/// Records dispatches into one command buffer and submits them.
pub struct Commands {
    device: Arc<Device>,
    cmd: vk::CommandBuffer,
    fence: Fence,
    descriptors: DescriptorPool,
    pool: CommandPool,
    recording: bool,
    sets: u32,
    descriptors_used: u32,
    profile: Option<Profile>,
}

impl Commands {
    /// A recorder on the device's compute queue.
    pub fn new(device: &Arc<Device>) -> Result<Self, VkError> {
        let d = device.raw();
        let pinfo = vk::CommandPoolCreateInfo::default()
            .queue_family_index(device.queue_family())
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: valid create infos throughout.
        let pool = CommandPool {
            device: device.clone(),
            raw: call("vkCreateCommandPool", unsafe {
                d.create_command_pool(&pinfo, None)
            })?,
        };
        let ainfo = vk::CommandBufferAllocateInfo::default()
            .command_pool(pool.raw)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: the pool is alive.
        let cmds = call("vkAllocateCommandBuffers", unsafe {
            d.allocate_command_buffers(&ainfo)
        })?;
        let cmd = cmds
            .first()
            .copied()
            .ok_or_else(|| VkError::Unsupported("no command buffer".into()))?;
        // SAFETY: valid create info.
        let fence = Fence {
            device: device.clone(),
            raw: call("vkCreateFence", unsafe {
                d.create_fence(&vk::FenceCreateInfo::default(), None)
            })?,
        };
        let sizes = [
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::STORAGE_BUFFER,
                descriptor_count: MAX_DESCRIPTORS,
            },
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::UNIFORM_TEXEL_BUFFER,
                descriptor_count: MAX_DESCRIPTORS,
            },
        ];
        let dinfo = vk::DescriptorPoolCreateInfo::default()
            .max_sets(MAX_SETS)
            .pool_sizes(&sizes);
        // SAFETY: valid create info.
        let descriptors = DescriptorPool {
            device: device.clone(),
            raw: call("vkCreateDescriptorPool", unsafe {
                d.create_descriptor_pool(&dinfo, None)
            })?,
        };
        Ok(Self {
            device: device.clone(),
            cmd,
            fence,
            descriptors,
            pool,
            recording: false,
            sets: 0,
            descriptors_used: 0,
            profile: std::env::var_os(PROFILE_ENV).map(|_| Profile::new()),
        })
    }

    fn begin(&mut self) -> Result<(), VkError> {
        if self.recording {
            return Ok(());
        }
        let d = self.device.raw();
        // SAFETY: no submission is pending (submit waits), so the pool and
        // buffer may be reset.
        unsafe {
            call(
                "vkResetDescriptorPool",
                d.reset_descriptor_pool(
                    self.descriptors.raw,
                    vk::DescriptorPoolResetFlags::empty(),
                ),
            )?;
            call(
                "vkResetCommandBuffer",
                d.reset_command_buffer(self.cmd, vk::CommandBufferResetFlags::empty()),
            )?;
            call(
                "vkBeginCommandBuffer",
                d.begin_command_buffer(
                    self.cmd,
                    &vk::CommandBufferBeginInfo::default()
                        .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
                ),
            )?;
        }
        self.recording = true;
        self.sets = 0;
        self.descriptors_used = 0;
        Ok(())
    }

    fn barrier(&self) {
        let mb = [vk::MemoryBarrier::default()
            .src_access_mask(vk::AccessFlags::SHADER_WRITE | vk::AccessFlags::TRANSFER_WRITE)
            .dst_access_mask(
                vk::AccessFlags::SHADER_READ
                    | vk::AccessFlags::SHADER_WRITE
                    | vk::AccessFlags::TRANSFER_WRITE,
            )];
        // SAFETY: recording is active.
        unsafe {
            self.device.raw().cmd_pipeline_barrier(
                self.cmd,
                vk::PipelineStageFlags::COMPUTE_SHADER | vk::PipelineStageFlags::TRANSFER,
                vk::PipelineStageFlags::COMPUTE_SHADER | vk::PipelineStageFlags::TRANSFER,
                vk::DependencyFlags::empty(),
                &mb,
                &[],
                &[],
            )
        };
    }

    /// Records `kernel` over `invocations` linear invocations (the shader
    /// computes its index as `gid.y · groups.x · local + gid.x`), binding
    /// `buffers` to bindings `0…` and pushing `push`.
    pub fn dispatch(
        &mut self,
        kernel: &Kernel,
        buffers: &[&Buffer],
        push: &[u32],
        invocations: u64,
    ) -> Result<(), VkError> {
        let groups = invocations.div_ceil(u64::from(kernel.local_size)).max(1);
        let gx = groups.min(MAX_GROUPS_X);
        let gy = groups.div_ceil(gx);
        if gy > MAX_GROUPS_X {
            return Err(VkError::Unsupported(format!(
                "{}: {invocations} invocations is too many",
                kernel.name()
            )));
        }
        self.record(kernel, buffers, push, gx as u32, gy as u32)
    }

    fn record(
        &mut self,
        kernel: &Kernel,
        buffers: &[&Buffer],
        push: &[u32],
        gx: u32,
        gy: u32,
    ) -> Result<(), VkError> {
        if buffers.len() != kernel.bindings() as usize || push.len() != kernel.push_words() as usize
        {
            return Err(VkError::BadInput(format!(
                "{}: {} buffers / {} push words given, {} / {} expected",
                kernel.name(),
                buffers.len(),
                push.len(),
                kernel.bindings(),
                kernel.push_words()
            )));
        }
        if kernel.bindings() > MAX_DESCRIPTORS {
            return Err(VkError::Unsupported(format!(
                "{}: {} bindings",
                kernel.name(),
                kernel.bindings()
            )));
        }
        if self.sets >= MAX_SETS || self.descriptors_used + kernel.bindings() > MAX_DESCRIPTORS {
            self.submit()?;
        }
        self.begin()?;
        let d = self.device.raw();
        let layouts = [kernel.set_layout()];
        let ainfo = vk::DescriptorSetAllocateInfo::default()
            .descriptor_pool(self.descriptors.raw)
            .set_layouts(&layouts);
        // SAFETY: the pool is alive and has room (counted in `sets`).
        let set = call("vkAllocateDescriptorSets", unsafe {
            d.allocate_descriptor_sets(&ainfo)
        })?[0];
        self.sets += 1;
        self.descriptors_used += kernel.bindings();
        let texels = kernel.texels();
        let infos: Vec<vk::DescriptorBufferInfo> = buffers
            .iter()
            .map(|b| vk::DescriptorBufferInfo {
                buffer: b.raw(),
                offset: 0,
                range: vk::WHOLE_SIZE,
            })
            .collect();
        let mut views = Vec::with_capacity(buffers.len());
        for (i, b) in buffers.iter().enumerate() {
            let ty = binding_type(texels, i as u32);
            let scalar = texels & scalar_texel_bit(i as u32) != 0;
            views.push(if ty == vk::DescriptorType::UNIFORM_TEXEL_BUFFER {
                let view = if scalar { b.scalar_view() } else { b.view() };
                view.ok_or_else(|| {
                    VkError::Unsupported(format!(
                        "{}: binding {i} needs a texel view ({} words)",
                        kernel.name(),
                        b.words()
                    ))
                })?
                .raw()
            } else {
                vk::BufferView::null()
            });
        }
        let writes: Vec<vk::WriteDescriptorSet> = infos
            .iter()
            .zip(&views)
            .enumerate()
            .map(|(i, (info, view))| {
                let w = vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(i as u32)
                    .descriptor_type(binding_type(texels, i as u32));
                if *view == vk::BufferView::null() {
                    w.buffer_info(std::slice::from_ref(info))
                } else {
                    w.texel_buffer_view(std::slice::from_ref(view))
                }
            })
            .collect();
        let bytes: Vec<u8> = push.iter().flat_map(|w| w.to_le_bytes()).collect();
        // SAFETY: recording is active; the set, pipeline and layout are valid
        // and the buffers outlive the submission (it is waited for).
        unsafe {
            d.update_descriptor_sets(&writes, &[]);
            d.cmd_bind_pipeline(self.cmd, vk::PipelineBindPoint::COMPUTE, kernel.pipeline());
            d.cmd_bind_descriptor_sets(
                self.cmd,
                vk::PipelineBindPoint::COMPUTE,
                kernel.layout(),
                0,
                &[set],
                &[],
            );
            d.cmd_push_constants(
                self.cmd,
                kernel.layout(),
                vk::ShaderStageFlags::COMPUTE,
                0,
                &bytes,
            );
            d.cmd_dispatch(self.cmd, gx, gy, 1);
        }
        self.barrier();
        if self.profile.is_some() {
            let (t0, c0) = (Instant::now(), process_cpu_seconds());
            self.submit()?;
            let (wall, cpu) = (t0.elapsed().as_secs_f64(), process_cpu_seconds() - c0);
            if let Some(p) = self.profile.as_mut() {
                let e = p.entry(kernel.name()).or_default();
                *e = (e.0 + 1, e.1 + wall, e.2 + cpu);
            }
        }
        Ok(())
    }

    /// Records zero-filling `buffer`.
    pub fn fill_zero(&mut self, buffer: &Buffer) -> Result<(), VkError> {
        self.begin()?;
        // SAFETY: recording is active; the buffer allows transfer writes.
        unsafe {
            self.device
                .raw()
                .cmd_fill_buffer(self.cmd, buffer.raw(), 0, vk::WHOLE_SIZE, 0)
        };
        self.barrier();
        Ok(())
    }

    /// Records copying the first `words` 4-byte words of `src` into `dst`.
    pub fn copy_words(&mut self, src: &Buffer, dst: &Buffer, words: usize) -> Result<(), VkError> {
        if words > src.words() || words > dst.words() {
            return Err(VkError::BadInput("copy past the end of a buffer".into()));
        }
        self.begin()?;
        let region = [vk::BufferCopy {
            src_offset: 0,
            dst_offset: 0,
            size: (words * 4) as u64,
        }];
        // SAFETY: recording is active; both buffers allow transfers and hold
        // `words` words.
        unsafe {
            self.device
                .raw()
                .cmd_copy_buffer(self.cmd, src.raw(), dst.raw(), &region)
        };
        self.barrier();
        Ok(())
    }

    /// Makes the recorded shader and transfer writes visible to the host's
    /// reads through mapped memory: a fence wait alone does not (the
    /// Vulkan spec's host-access rules).
    fn host_read_barrier(&self) {
        let mb = [vk::MemoryBarrier::default()
            .src_access_mask(vk::AccessFlags::SHADER_WRITE | vk::AccessFlags::TRANSFER_WRITE)
            .dst_access_mask(vk::AccessFlags::HOST_READ)];
        // SAFETY: recording is active.
        unsafe {
            self.device.raw().cmd_pipeline_barrier(
                self.cmd,
                vk::PipelineStageFlags::COMPUTE_SHADER | vk::PipelineStageFlags::TRANSFER,
                vk::PipelineStageFlags::HOST,
                vk::DependencyFlags::empty(),
                &mb,
                &[],
                &[],
            )
        };
    }

    /// Submits what was recorded and waits for it to finish; the device's
    /// writes are then visible to the host.
    pub fn submit(&mut self) -> Result<(), VkError> {
        if !self.recording {
            return Ok(());
        }
        self.host_read_barrier();
        let d = self.device.raw();
        self.recording = false;
        let cmds = [self.cmd];
        let submit = [vk::SubmitInfo::default().command_buffers(&cmds)];
        // SAFETY: the command buffer is fully recorded; the fence is unsignalled.
        unsafe {
            call("vkEndCommandBuffer", d.end_command_buffer(self.cmd))?;
            call(
                "vkQueueSubmit",
                d.queue_submit(self.device.queue(), &submit, self.fence.raw),
            )?;
            call(
                "vkWaitForFences",
                d.wait_for_fences(&[self.fence.raw], true, u64::MAX),
            )?;
            call("vkResetFences", d.reset_fences(&[self.fence.raw]))?;
        }
        Ok(())
    }
}

impl Drop for Commands {
    fn drop(&mut self) {
        if let Some(p) = &self.profile {
            eprintln!("{PROFILE_ENV}: kernel, dispatches, wall s, process CPU s (all frames)");
            for (name, (n, wall, cpu)) in p {
                eprintln!("{PROFILE_ENV}: {name:<16} {n:>6} {wall:>9.3} {cpu:>9.2}");
            }
        }
        if self.recording {
            // SAFETY: ending an unsubmitted recording before the pool goes.
            unsafe {
                let _ = self.device.raw().end_command_buffer(self.cmd);
            }
        }
        let _ = &self.pool;
    }
}
