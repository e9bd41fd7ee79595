//! Storage buffers: one owner for the `VkDeviceMemory`, one for the
//! `VkBuffer`, both released on drop.
//!
//! Buffers are host-visible and coherent, mapped for their whole life, so
//! uploads and read-backs are plain copies (on lavapipe all memory is host
//! memory anyway). Contents are `f32`/`u32` words.

use crate::context::Device;
use crate::error::{call, VkError};
use ash::vk;
use std::sync::Arc;

/// Owner of one `VkDeviceMemory` allocation, mapped.
pub struct Memory {
    device: Arc<Device>,
    raw: vk::DeviceMemory,
    ptr: *mut u8,
    size: usize,
}

impl Drop for Memory {
    fn drop(&mut self) {
        // SAFETY: the memory belongs to `device`; the buffer bound to it is gone.
        unsafe {
            self.device.raw().unmap_memory(self.raw);
            self.device.raw().free_memory(self.raw, None);
        }
    }
}

/// Owner of a `VkBufferView` (the whole buffer as `R32G32B32A32_SFLOAT`
/// texels), through which kernels read a buffer as a texel buffer: on
/// lavapipe a texel fetch is a gather without the per-lane bounds-check
/// branches of a storage-buffer load.
pub struct BufferView {
    device: Arc<Device>,
    raw: vk::BufferView,
}

impl Drop for BufferView {
    fn drop(&mut self) {
        // SAFETY: owned by `device`; no pending submission uses it.
        unsafe { self.device.raw().destroy_buffer_view(self.raw, None) };
    }
}

impl BufferView {
    /// The Vulkan handle.
    pub fn raw(&self) -> vk::BufferView {
        self.raw
    }
}

/// A storage buffer of `len` 4-byte words with its own memory (and, when
/// its length is a whole number of vec4 texels within the device's limit,
/// a vec4 texel view; within the limit, a scalar `r32f` texel view).
pub struct Buffer {
    device: Arc<Device>,
    view: Option<BufferView>,
    scalar_view: Option<BufferView>,
    raw: vk::Buffer,
    memory: Memory,
    words: usize,
}

// SAFETY: the mapped pointer is only dereferenced through `&self`/`&mut self`
// methods; Vulkan handles may be used from any thread with external sync.
unsafe impl Send for Buffer {}

impl Drop for Buffer {
    fn drop(&mut self) {
        // The views go before their buffer.
        drop(self.view.take());
        drop(self.scalar_view.take());
        // SAFETY: the buffer belongs to `device` and no command uses it anymore
        // (every submission is waited for).
        unsafe { self.device.raw().destroy_buffer(self.raw, None) };
    }
}

impl Buffer {
    /// A buffer of `words` 4-byte words (at least one).
    pub fn new(device: &Arc<Device>, words: usize) -> Result<Self, VkError> {
        let bytes = (words.max(1) * 4) as u64;
        let range = u64::from(device.limits().max_storage_buffer_range);
        if bytes > range {
            return Err(VkError::Unsupported(format!(
                "a buffer of {bytes} bytes exceeds maxStorageBufferRange ({range})"
            )));
        }
        let info = vk::BufferCreateInfo::default()
            .size(bytes)
            .usage(
                vk::BufferUsageFlags::STORAGE_BUFFER
                    | vk::BufferUsageFlags::UNIFORM_TEXEL_BUFFER
                    | vk::BufferUsageFlags::STORAGE_TEXEL_BUFFER
                    | vk::BufferUsageFlags::TRANSFER_DST
                    | vk::BufferUsageFlags::TRANSFER_SRC,
            )
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        let d = device.raw();
        // SAFETY: valid create info.
        let raw = call("vkCreateBuffer", unsafe { d.create_buffer(&info, None) })?;
        // SAFETY: `raw` was just created on `d`.
        let req = unsafe { d.get_buffer_memory_requirements(raw) };
        let want = vk::MemoryPropertyFlags::HOST_VISIBLE | vk::MemoryPropertyFlags::HOST_COHERENT;
        let props = device.memory_properties();
        let Some(type_index) = (0..props.memory_type_count).find(|&i| {
            req.memory_type_bits & (1 << i) != 0
                && props.memory_types[i as usize].property_flags.contains(want)
        }) else {
            // SAFETY: `raw` is unused.
            unsafe { d.destroy_buffer(raw, None) };
            return Err(VkError::Unsupported(
                "no host-visible coherent memory".into(),
            ));
        };
        let alloc = vk::MemoryAllocateInfo::default()
            .allocation_size(req.size)
            .memory_type_index(type_index);
        // SAFETY: valid allocation info.
        let mem = match unsafe { d.allocate_memory(&alloc, None) } {
            Ok(m) => m,
            Err(result) => {
                // SAFETY: `raw` is unused.
                unsafe { d.destroy_buffer(raw, None) };
                return Err(VkError::Call {
                    what: "vkAllocateMemory",
                    result,
                });
            }
        };
        // SAFETY: memory of a compatible type, freshly allocated, mapped once.
        let mapped = unsafe {
            d.bind_buffer_memory(raw, mem, 0)
                .and_then(|_| d.map_memory(mem, 0, vk::WHOLE_SIZE, vk::MemoryMapFlags::empty()))
        };
        let ptr = match mapped {
            Ok(p) => p.cast::<u8>(),
            Err(result) => {
                // SAFETY: both handles are unused.
                unsafe {
                    d.destroy_buffer(raw, None);
                    d.free_memory(mem, None);
                }
                return Err(VkError::Call {
                    what: "vkMapMemory",
                    result,
                });
            }
        };
        let texels = words.max(1) / 4;
        let max_texels = device.limits().max_texel_buffer_elements as usize;
        let make_view = |format: vk::Format| -> Result<BufferView, VkError> {
            let info = vk::BufferViewCreateInfo::default()
                .buffer(raw)
                .format(format)
                .offset(0)
                .range(vk::WHOLE_SIZE);
            // SAFETY: the buffer is bound to memory and allows texel use.
            match unsafe { d.create_buffer_view(&info, None) } {
                Ok(v) => Ok(BufferView {
                    device: device.clone(),
                    raw: v,
                }),
                Err(result) => Err(VkError::Call {
                    what: "vkCreateBufferView",
                    result,
                }),
            }
        };
        let views = (|| {
            let view = (words.max(1) % 4 == 0 && texels <= max_texels)
                .then(|| make_view(vk::Format::R32G32B32A32_SFLOAT))
                .transpose()?;
            let scalar_view = (words.max(1) <= max_texels)
                .then(|| make_view(vk::Format::R32_SFLOAT))
                .transpose()?;
            Ok((view, scalar_view))
        })();
        let (view, scalar_view) = match views {
            Ok(v) => v,
            Err(e) => {
                // SAFETY: both handles are unused (views made so far are
                // dropped with the closure's result).
                unsafe {
                    d.destroy_buffer(raw, None);
                    d.free_memory(mem, None);
                }
                return Err(e);
            }
        };
        Ok(Self {
            device: device.clone(),
            view,
            scalar_view,
            raw,
            memory: Memory {
                device: device.clone(),
                raw: mem,
                ptr,
                size: req.size as usize,
            },
            words: words.max(1),
        })
    }

    /// The Vulkan handle.
    pub fn raw(&self) -> vk::Buffer {
        self.raw
    }

    /// The texel view (vec4 texels), if the buffer has one.
    pub fn view(&self) -> Option<&BufferView> {
        self.view.as_ref()
    }

    /// The scalar texel view (`r32f` texels), if the buffer has one.
    pub fn scalar_view(&self) -> Option<&BufferView> {
        self.scalar_view.as_ref()
    }

    /// Length in 4-byte words.
    pub fn words(&self) -> usize {
        self.words
    }

    /// The mapped contents as words (only while no submission runs).
    fn slice(&self) -> &[u32] {
        debug_assert!(self.memory.size >= self.words * 4);
        // SAFETY: the mapping covers `words·4` bytes, 4-aligned (Vulkan maps
        // at ≥ minMemoryMapAlignment), and lives as long as `self`.
        unsafe { std::slice::from_raw_parts(self.memory.ptr.cast::<u32>(), self.words) }
    }

    fn slice_mut(&mut self) -> &mut [u32] {
        // SAFETY: as in `slice`, and `&mut self` makes the access exclusive.
        unsafe { std::slice::from_raw_parts_mut(self.memory.ptr.cast::<u32>(), self.words) }
    }

    /// The mapped contents as 4-byte words, for writing in place (only while
    /// no submission runs: `&mut self` and the waiting submissions of
    /// [`crate::commands::Commands`] make that so).
    pub fn words_mut(&mut self) -> &mut [u32] {
        self.slice_mut()
    }

    /// Copies `data` into the buffer from word `offset`.
    pub fn write_f32(&mut self, offset: usize, data: &[f32]) -> Result<(), VkError> {
        let dst = self
            .slice_mut()
            .get_mut(offset..offset + data.len())
            .ok_or_else(|| VkError::BadInput("write past the end of a buffer".into()))?;
        for (d, s) in dst.iter_mut().zip(data) {
            *d = s.to_bits();
        }
        Ok(())
    }

    /// Copies bytes into the buffer (packed four per word, little-endian), from word 0.
    pub fn write_bytes(&mut self, data: &[u8]) -> Result<(), VkError> {
        if data.len() > self.words * 4 {
            return Err(VkError::BadInput("bytes past the end of a buffer".into()));
        }
        let dst = self.slice_mut();
        for (w, chunk) in dst.iter_mut().zip(data.chunks(4)) {
            let mut b = [0u8; 4];
            b[..chunk.len()].copy_from_slice(chunk);
            *w = u32::from_le_bytes(b);
        }
        Ok(())
    }

    /// Reads `len` floats from word `offset`.
    pub fn read_f32(&self, offset: usize, len: usize) -> Result<Vec<f32>, VkError> {
        let src = self
            .slice()
            .get(offset..offset + len)
            .ok_or_else(|| VkError::BadInput("read past the end of a buffer".into()))?;
        Ok(src.iter().map(|&w| f32::from_bits(w)).collect())
    }
}
