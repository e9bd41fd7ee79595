//! Instance, physical device choice, logical device and compute queue.
//!
//! Device choice: the environment variable `OMNISLAM_VULKAN_DEVICE` (or the
//! `device` argument of [`Context::new`]) is either a device index in
//! enumeration order or a case-insensitive substring of the device name
//! (e.g. `llvmpipe`); by default a discrete GPU is preferred, then an
//! integrated one, then anything (lavapipe).

use crate::error::{call, VkError};
use ash::vk;
use std::ffi::CStr;
use std::sync::Arc;

/// The environment variable that selects the device.
pub const DEVICE_ENV: &str = "OMNISLAM_VULKAN_DEVICE";

/// Owner of the `VkInstance` (and the loaded library).
pub struct Instance {
    entry: ash::Entry,
    raw: ash::Instance,
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: every child object holds an `Arc` to this instance, so none is alive.
        unsafe { self.raw.destroy_instance(None) };
    }
}

impl Instance {
    /// The ash instance.
    pub fn raw(&self) -> &ash::Instance {
        &self.raw
    }

    /// The loaded entry points.
    pub fn entry(&self) -> &ash::Entry {
        &self.entry
    }
}

/// Owner of the `VkDevice`; every other object keeps it alive through an `Arc`.
pub struct Device {
    instance: Arc<Instance>,
    physical: vk::PhysicalDevice,
    raw: ash::Device,
    queue: vk::Queue,
    queue_family: u32,
    name: String,
    limits: vk::PhysicalDeviceLimits,
    memory: vk::PhysicalDeviceMemoryProperties,
    subgroup: Subgroups,
}

/// What the device's subgroups offer compute shaders (Vulkan 1.1
/// `VkPhysicalDeviceSubgroupProperties`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Subgroups {
    /// Invocations per subgroup (8 on lavapipe with 256-bit vectors).
    pub size: u32,
    /// Basic, arithmetic and relative-shuffle operations are supported in
    /// the compute stage.
    pub compute_ops: bool,
}

impl Drop for Device {
    fn drop(&mut self) {
        // SAFETY: all objects made from this device hold an `Arc` to it and are gone.
        unsafe {
            let _ = self.raw.device_wait_idle();
            self.raw.destroy_device(None);
        }
    }
}

impl Device {
    /// The ash device.
    pub fn raw(&self) -> &ash::Device {
        &self.raw
    }

    /// The compute queue.
    pub fn queue(&self) -> vk::Queue {
        self.queue
    }

    /// The compute queue's family.
    pub fn queue_family(&self) -> u32 {
        self.queue_family
    }

    /// The physical device's name (e.g. `llvmpipe (LLVM 15.0.6, 256 bits)`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The physical device's limits.
    pub fn limits(&self) -> &vk::PhysicalDeviceLimits {
        &self.limits
    }

    /// Memory types of the physical device.
    pub fn memory_properties(&self) -> &vk::PhysicalDeviceMemoryProperties {
        &self.memory
    }

    /// The subgroups' size and the operations the kernels need.
    pub fn subgroups(&self) -> Subgroups {
        self.subgroup
    }

    /// The instance.
    pub fn instance(&self) -> &Arc<Instance> {
        &self.instance
    }

    /// The physical device.
    pub fn physical(&self) -> vk::PhysicalDevice {
        self.physical
    }
}

/// A Vulkan device ready for compute work.
#[derive(Clone)]
pub struct Context {
    device: Arc<Device>,
}

fn device_name(props: &vk::PhysicalDeviceProperties) -> String {
    props
        .device_name_as_c_str()
        .map(|c: &CStr| c.to_string_lossy().into_owned())
        .unwrap_or_else(|_| "<unnamed>".to_owned())
}

impl Context {
    /// Opens the device chosen by `device` (an index or a name substring),
    /// else by the `OMNISLAM_VULKAN_DEVICE` environment variable, else the
    /// best available. All failures to find a working driver map to
    /// [`VkError::NoVulkan`].
    pub fn new(device: Option<&str>) -> Result<Self, VkError> {
        // SAFETY: loading the system's Vulkan loader; no other library state is touched.
        let entry = unsafe { ash::Entry::load() }
            .map_err(|e| VkError::NoVulkan(format!("cannot load the Vulkan loader: {e}")))?;
        let app = vk::ApplicationInfo::default()
            .application_name(c"omnislam")
            .api_version(vk::API_VERSION_1_1);
        let info = vk::InstanceCreateInfo::default().application_info(&app);
        // SAFETY: valid create info; the instance is owned by `Instance` below.
        let raw = unsafe { entry.create_instance(&info, None) }
            .map_err(|e| VkError::NoVulkan(format!("vkCreateInstance: {e}")))?;
        let instance = Arc::new(Instance { entry, raw });
        // SAFETY: the instance is alive.
        let physicals = unsafe { instance.raw.enumerate_physical_devices() }
            .map_err(|e| VkError::NoVulkan(format!("vkEnumeratePhysicalDevices: {e}")))?;
        if physicals.is_empty() {
            return Err(VkError::NoVulkan("no Vulkan device found".into()));
        }
        let props: Vec<vk::PhysicalDeviceProperties> = physicals
            .iter()
            // SAFETY: handles from enumerate_physical_devices.
            .map(|&p| unsafe { instance.raw.get_physical_device_properties(p) })
            .collect();
        let choice = device
            .map(str::to_owned)
            .or_else(|| std::env::var(DEVICE_ENV).ok())
            .filter(|s| !s.trim().is_empty());
        let index = match choice {
            Some(sel) => {
                let sel = sel.trim();
                let by_index = sel.parse::<usize>().ok().filter(|&i| i < physicals.len());
                let by_name = || {
                    props
                        .iter()
                        .position(|p| device_name(p).to_lowercase().contains(&sel.to_lowercase()))
                };
                by_index.or_else(by_name).ok_or_else(|| {
                    let names: Vec<String> = props.iter().map(device_name).collect();
                    VkError::NoSuchDevice(format!(
                        "no Vulkan device matches `{sel}` ({DEVICE_ENV}); available: {names:?}"
                    ))
                })?
            }
            None => {
                let rank = |t: vk::PhysicalDeviceType| match t {
                    vk::PhysicalDeviceType::DISCRETE_GPU => 0,
                    vk::PhysicalDeviceType::INTEGRATED_GPU => 1,
                    vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
                    _ => 3,
                };
                (0..physicals.len())
                    .min_by_key(|&i| rank(props[i].device_type))
                    .unwrap_or(0)
            }
        };
        let physical = physicals[index];
        // SAFETY: valid physical device.
        let families = unsafe {
            instance
                .raw
                .get_physical_device_queue_family_properties(physical)
        };
        let queue_family = families
            .iter()
            .position(|f| f.queue_flags.contains(vk::QueueFlags::COMPUTE))
            .ok_or_else(|| VkError::Unsupported("device has no compute queue".into()))?
            as u32;
        let priorities = [1.0f32];
        let queue_info = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(queue_family)
            .queue_priorities(&priorities)];
        let dinfo = vk::DeviceCreateInfo::default().queue_create_infos(&queue_info);
        // SAFETY: valid create info for this physical device.
        let raw = call("vkCreateDevice", unsafe {
            instance.raw.create_device(physical, &dinfo, None)
        })?;
        // SAFETY: the family and index 0 were requested above.
        let queue = unsafe { raw.get_device_queue(queue_family, 0) };
        // SAFETY: valid physical device.
        let memory = unsafe { instance.raw.get_physical_device_memory_properties(physical) };
        let mut sg = vk::PhysicalDeviceSubgroupProperties::default();
        let mut p2 = vk::PhysicalDeviceProperties2::default().push_next(&mut sg);
        // SAFETY: valid physical device of a Vulkan 1.1 instance.
        unsafe {
            instance
                .raw
                .get_physical_device_properties2(physical, &mut p2)
        };
        let need = vk::SubgroupFeatureFlags::BASIC
            | vk::SubgroupFeatureFlags::ARITHMETIC
            | vk::SubgroupFeatureFlags::SHUFFLE_RELATIVE;
        let subgroup = Subgroups {
            size: sg.subgroup_size,
            compute_ops: sg.supported_operations.contains(need)
                && sg.supported_stages.contains(vk::ShaderStageFlags::COMPUTE),
        };
        let device = Arc::new(Device {
            name: device_name(&props[index]),
            limits: props[index].limits,
            instance,
            physical,
            raw,
            queue,
            queue_family,
            memory,
            subgroup,
        });
        Ok(Self { device })
    }

    /// The device.
    pub fn device(&self) -> &Arc<Device> {
        &self.device
    }

    /// The device's name.
    pub fn name(&self) -> &str {
        self.device.name()
    }
}
