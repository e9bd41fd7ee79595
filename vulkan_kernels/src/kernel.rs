//! Compute kernels: owners of the shader module, descriptor-set layout,
//! pipeline layout and pipeline, each released on drop.
//!
//! Every kernel binds `bindings` storage buffers (set 0, bindings `0…`) and
//! takes its parameters as push constants (4-byte words).

use crate::context::Device;
use crate::error::{call, VkError};
use ash::vk;
use std::sync::Arc;

/// Owner of a `VkShaderModule`.
pub struct ShaderModule {
    device: Arc<Device>,
    raw: vk::ShaderModule,
}

impl Drop for ShaderModule {
    fn drop(&mut self) {
        // SAFETY: the module belongs to `device`; pipelines made from it keep no reference.
        unsafe { self.device.raw().destroy_shader_module(self.raw, None) };
    }
}

impl ShaderModule {
    /// A module from SPIR-V bytes.
    pub fn new(device: &Arc<Device>, spirv: &[u8]) -> Result<Self, VkError> {
        let words = ash::util::read_spv(&mut std::io::Cursor::new(spirv))
            .map_err(|e| VkError::BadInput(format!("SPIR-V: {e}")))?;
        let info = vk::ShaderModuleCreateInfo::default().code(&words);
        // SAFETY: validated SPIR-V (build.rs runs spirv-val).
        let raw = call("vkCreateShaderModule", unsafe {
            device.raw().create_shader_module(&info, None)
        })?;
        Ok(Self {
            device: device.clone(),
            raw,
        })
    }
}

/// Owner of a `VkDescriptorSetLayout`.
pub struct DescriptorSetLayout {
    device: Arc<Device>,
    raw: vk::DescriptorSetLayout,
}

impl Drop for DescriptorSetLayout {
    fn drop(&mut self) {
        // SAFETY: owned by `device`; no pipeline layout using it outlives the kernel.
        unsafe {
            self.device
                .raw()
                .destroy_descriptor_set_layout(self.raw, None)
        };
    }
}

impl DescriptorSetLayout {
    /// `bindings` storage buffers for the compute stage.
    pub fn storage_buffers(device: &Arc<Device>, bindings: u32) -> Result<Self, VkError> {
        Self::with_texels(device, bindings, 0)
    }

    /// `bindings` buffers for the compute stage, typed by [`binding_type`].
    pub fn with_texels(device: &Arc<Device>, bindings: u32, texels: u64) -> Result<Self, VkError> {
        let b: Vec<vk::DescriptorSetLayoutBinding> = (0..bindings)
            .map(|i| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(i)
                    .descriptor_type(binding_type(texels, i))
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::COMPUTE)
            })
            .collect();
        let info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&b);
        // SAFETY: valid create info.
        let raw = call("vkCreateDescriptorSetLayout", unsafe {
            device.raw().create_descriptor_set_layout(&info, None)
        })?;
        Ok(Self {
            device: device.clone(),
            raw,
        })
    }

    /// The Vulkan handle.
    pub fn raw(&self) -> vk::DescriptorSetLayout {
        self.raw
    }
}

/// Bit of a texel mask that makes binding `i` a uniform texel buffer read
/// through the buffer's scalar `r32f` view (`samplerBuffer`, one float per
/// texel): bit `32 + i`.
pub const fn scalar_texel_bit(i: u32) -> u64 {
    1 << (32 + i)
}

/// The descriptor type of binding `i` (`< 32`) under the texel mask
/// `texels`: bit `i` (vec4 texels) or bit `32 + i` (scalar texels, see
/// [`scalar_texel_bit`]) set, a uniform texel buffer (`samplerBuffer`);
/// else a storage buffer.
pub fn binding_type(texels: u64, i: u32) -> vk::DescriptorType {
    if i < 32 && texels & ((1 << i) | scalar_texel_bit(i)) != 0 {
        vk::DescriptorType::UNIFORM_TEXEL_BUFFER
    } else {
        vk::DescriptorType::STORAGE_BUFFER
    }
}

/// Owner of a `VkPipelineLayout`.
pub struct PipelineLayout {
    device: Arc<Device>,
    raw: vk::PipelineLayout,
}

impl Drop for PipelineLayout {
    fn drop(&mut self) {
        // SAFETY: owned by `device`; its pipeline is destroyed first (field order).
        unsafe { self.device.raw().destroy_pipeline_layout(self.raw, None) };
    }
}

/// Owner of a compute `VkPipeline`.
pub struct Pipeline {
    device: Arc<Device>,
    raw: vk::Pipeline,
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        // SAFETY: owned by `device`; every submission using it has completed.
        unsafe { self.device.raw().destroy_pipeline(self.raw, None) };
    }
}

/// A compute kernel: pipeline, layouts and shader module.
pub struct Kernel {
    // Field order is drop order: pipeline before its layouts and module.
    pipeline: Pipeline,
    layout: PipelineLayout,
    set_layout: DescriptorSetLayout,
    _module: ShaderModule,
    bindings: u32,
    texels: u64,
    push_words: u32,
    /// Invocations per workgroup along x (the shader's `local_size_x`).
    pub local_size: u32,
    name: &'static str,
}

impl Kernel {
    /// Builds the kernel `name` from SPIR-V with `bindings` storage buffers,
    /// `push_words` words of push constants and workgroup size `local_size`.
    pub fn new(
        device: &Arc<Device>,
        name: &'static str,
        spirv: &[u8],
        bindings: u32,
        push_words: u32,
        local_size: u32,
    ) -> Result<Self, VkError> {
        Self::specialized(
            device,
            name,
            spirv,
            bindings,
            push_words,
            local_size,
            &[],
            0,
        )
    }

    /// As [`Self::new`], with 32-bit specialization constants: `spec[i]` is
    /// `constant_id = i` (sizes the shader's compiler can unroll loops over),
    /// and the bindings are typed by the texel mask `texels` ([`binding_type`]:
    /// uniform texel buffers, `samplerBuffer`, of vec4 or scalar texels,
    /// instead of storage buffers).
    #[allow(clippy::too_many_arguments)]
    pub fn specialized(
        device: &Arc<Device>,
        name: &'static str,
        spirv: &[u8],
        bindings: u32,
        push_words: u32,
        local_size: u32,
        spec: &[u32],
        texels: u64,
    ) -> Result<Self, VkError> {
        let module = ShaderModule::new(device, spirv)?;
        let set_layout = DescriptorSetLayout::with_texels(device, bindings, texels)?;
        let ranges = [vk::PushConstantRange::default()
            .stage_flags(vk::ShaderStageFlags::COMPUTE)
            .offset(0)
            .size(push_words * 4)];
        let sets = [set_layout.raw];
        let info = vk::PipelineLayoutCreateInfo::default()
            .set_layouts(&sets)
            .push_constant_ranges(&ranges);
        // SAFETY: valid create info.
        let raw_layout = call("vkCreatePipelineLayout", unsafe {
            device.raw().create_pipeline_layout(&info, None)
        })?;
        let layout = PipelineLayout {
            device: device.clone(),
            raw: raw_layout,
        };
        let entries: Vec<vk::SpecializationMapEntry> = (0..spec.len() as u32)
            .map(|i| vk::SpecializationMapEntry {
                constant_id: i,
                offset: 4 * i,
                size: 4,
            })
            .collect();
        let data: Vec<u8> = spec.iter().flat_map(|w| w.to_le_bytes()).collect();
        let spec_info = vk::SpecializationInfo::default()
            .map_entries(&entries)
            .data(&data);
        let mut stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(module.raw)
            .name(c"main");
        if !spec.is_empty() {
            stage = stage.specialization_info(&spec_info);
        }
        let cinfo = [vk::ComputePipelineCreateInfo::default()
            .stage(stage)
            .layout(layout.raw)];
        // SAFETY: valid create info; module and layout are alive.
        let pipelines = unsafe {
            device
                .raw()
                .create_compute_pipelines(vk::PipelineCache::null(), &cinfo, None)
        }
        .map_err(|(_, result)| VkError::Call {
            what: "vkCreateComputePipelines",
            result,
        })?;
        let raw = pipelines
            .first()
            .copied()
            .ok_or_else(|| VkError::Unsupported(format!("no pipeline for {name}")))?;
        Ok(Self {
            pipeline: Pipeline {
                device: device.clone(),
                raw,
            },
            layout,
            set_layout,
            _module: module,
            bindings,
            texels,
            push_words,
            local_size,
            name,
        })
    }

    /// The pipeline handle.
    pub fn pipeline(&self) -> vk::Pipeline {
        self.pipeline.raw
    }

    /// The pipeline layout handle.
    pub fn layout(&self) -> vk::PipelineLayout {
        self.layout.raw
    }

    /// The descriptor-set layout handle.
    pub fn set_layout(&self) -> vk::DescriptorSetLayout {
        self.set_layout.raw
    }

    /// Number of storage-buffer bindings.
    pub fn bindings(&self) -> u32 {
        self.bindings
    }

    /// The bindings' texel mask (see [`binding_type`]).
    pub fn texels(&self) -> u64 {
        self.texels
    }

    /// Push-constant words.
    pub fn push_words(&self) -> u32 {
        self.push_words
    }

    /// The kernel's name.
    pub fn name(&self) -> &'static str {
        self.name
    }
}
