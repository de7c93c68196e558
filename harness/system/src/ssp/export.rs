//! `harness export-ssp`: a scenario written as an SSP 1.0 archive, a step
//! per part of `SystemStructure.ssd`.

use super::{SideFile, ANNOTATION_TYPE, PARAMETER_SET, SIDE_FILE, SSD};
use crate::scenario::{Instance, Scenario, StartValue};
use model_description::{Causality, VariableKind};
use quick_xml::events::{BytesDecl, BytesStart, Event};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

const NS_SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
const NS_SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
const NS_SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
const NS_OSP: &str = "http://opensimulationplatform.com/SSP/OSPAnnotations";
const NS_HARVEST: &str = "https://vehicle-harvesting.org/SSP/annotations";

/// What an export wrote.
#[derive(Debug)]
pub struct Exported {
    pub components: usize,
    pub connections: usize,
    pub parameters: usize,
    pub fmus: Vec<String>,
}

/// Why a scenario could not be exported.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The scenario file (read again for the side file's keys), or an FMU.
    #[error("{path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path}: {source}")]
    Toml { path: PathBuf, source: toml::de::Error },
    #[error("instance '{0}': an SSP component is named by it, and so is its FMU in the archive: use letters, digits, '_' and '-'")]
    InstanceName(String),
    #[error("{values} resolved values for {connections} parameter connections")]
    Resolved { values: usize, connections: usize },
    #[error("writing {SSD}: {0}")]
    Xml(#[source] std::io::Error),
    #[error("writing {SIDE_FILE}: {0}")]
    Side(#[source] toml::ser::Error),
    #[error("{path}: {source}")]
    Write { path: PathBuf, source: std::io::Error },
    #[error("{path}: {source}")]
    Zip { path: PathBuf, source: zip::result::ZipError },
    /// A component FMU of this project could not be given the scenario's
    /// values as its start values.
    #[error("instance '{instance}': {source}")]
    Repack { instance: String, source: crate::repack::RepackError },
    #[error("a temporary folder for the repacked FMUs: {0}")]
    Temp(#[source] std::io::Error),
}

type Writer = quick_xml::Writer<Vec<u8>>;

/// The SSV/SSC element name and value text of a start value.
fn ssv_value(v: &StartValue) -> (&'static str, String) {
    match v {
        StartValue::Real(x) => ("ssv:Real", format!("{x:?}")),
        StartValue::Integer(x) => ("ssv:Integer", x.to_string()),
        StartValue::Boolean(x) => ("ssv:Boolean", x.to_string()),
        StartValue::String(x) => ("ssv:String", x.clone()),
    }
}

fn ssc_type(kind: &VariableKind) -> &'static str {
    match kind {
        VariableKind::Real(_) => "ssc:Real",
        VariableKind::Integer(_) | VariableKind::Enumeration(_) => "ssc:Integer",
        VariableKind::Boolean(_) => "ssc:Boolean",
        VariableKind::String(_) => "ssc:String",
    }
}

fn open(w: &mut Writer, tag: BytesStart) -> std::io::Result<()> {
    w.write_event(Event::Start(tag))
}

fn close(w: &mut Writer, tags: &[&str]) -> std::io::Result<()> {
    for tag in tags {
        w.write_event(Event::End(BytesStart::new(*tag).to_end()))?;
    }
    Ok(())
}

/// Writes `scenario` as an SSP 1.0 archive at `out`. `resolved` holds the
/// value of each of its parameter connections, in their order, as the
/// master's initialization resolved them. The scenario's file is read again
/// for the keys that go to [`SIDE_FILE`] (bonds, figures, record, ledgers).
pub fn export(scenario: &Scenario, resolved: &[StartValue], out: &Path) -> Result<Exported, ExportError> {
    let path = &scenario.path;
    let text = std::fs::read_to_string(path).map_err(|source| ExportError::Read { path: path.clone(), source })?;
    let file: toml::Table = toml::from_str(&text).map_err(|source| ExportError::Toml { path: path.clone(), source })?;
    for i in &scenario.instances {
        if i.name.is_empty() || !i.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
            return Err(ExportError::InstanceName(i.name.clone()));
        }
    }
    if resolved.len() != scenario.parameter_connections.len() {
        return Err(ExportError::Resolved {
            values: resolved.len(),
            connections: scenario.parameter_connections.len(),
        });
    }
    let mut parameters = parameters(scenario, resolved);
    // One archive entry per component, even for instances of one FMU: Ecos
    // 0.7.2 mixes up components that share a source (docs/ssp.md). Each FMU
    // of this project carries the component's values as its start values,
    // so that a tool that skips the ParameterBindings runs the same system.
    let repacked = tempfile::Builder::new()
        .prefix(&harness_host::cleanup::temp_prefix(std::process::id()))
        .tempdir()
        .map_err(ExportError::Temp)?;
    let mut sources: Vec<(PathBuf, String)> = Vec::new();
    for (inst, values) in scenario.instances.iter().zip(parameters.iter_mut()) {
        let entry = format!("resources/{}.fmu", inst.name);
        let files = crate::repack::carried_files(inst, values)
            .map_err(|source| ExportError::Repack { instance: inst.name.clone(), source })?;
        sources.push((with_start_values(inst, values, &files, repacked.path())?, entry));
    }
    let mut w = quick_xml::Writer::new_with_indent(Vec::new(), b' ', 2);
    let n_parameters = write_ssd(&mut w, scenario, &parameters, &sources).map_err(ExportError::Xml)?;
    let mut ssd = w.into_inner();
    ssd.push(b'\n');
    let side_text = format!(
        "# What SSP cannot carry of scenario {}: bonds, figures, record, ledger roles,\n# the algorithm (docs/ssp.md). `harness run` on the archive reads it back.\n{}",
        scenario.path.display(),
        toml::to_string(&side_file(&file, scenario)).map_err(ExportError::Side)?
    );
    write_archive(out, &ssd, &sources, &side_text)?;
    Ok(Exported {
        components: scenario.instances.len(),
        connections: scenario.connections.len(),
        parameters: n_parameters,
        fmus: sources.into_iter().map(|(_, e)| e).collect(),
    })
}

/// The FMU of `inst` to put into the archive: for a unit of this project
/// (built by fmu-builder, whose binary accepts a re-packaged description), a
/// copy in `dir` with the component's parameter values as start values, as
/// `harness repack` writes it, and `files` in its `resources/`; any other FMU
/// as it is, its values in the bindings only.
fn with_start_values(
    inst: &Instance,
    values: &[(String, StartValue)],
    files: &[(String, PathBuf)],
    dir: &Path,
) -> Result<PathBuf, ExportError> {
    let desc = &inst.fmu.description;
    let ours = crate::repack::ours(inst);
    let starts: Vec<(String, StartValue)> = values
        .iter()
        .filter(|(name, _)| desc.variable(name).is_some_and(|v| v.causality == Causality::Parameter))
        .cloned()
        .collect();
    if !ours || starts.is_empty() {
        return Ok(inst.fmu_path.clone());
    }
    let out = dir.join(format!("{}.fmu", inst.name));
    crate::repack::with_start_values_and_files(&inst.fmu_path, &out, &starts, files)
        .map_err(|source| ExportError::Repack { instance: inst.name.clone(), source })?;
    Ok(out)
}

/// Per instance: its start values, then what its parameter connections set.
fn parameters(scenario: &Scenario, resolved: &[StartValue]) -> Vec<Vec<(String, StartValue)>> {
    let mut parameters: Vec<Vec<(String, StartValue)>> = vec![Vec::new(); scenario.instances.len()];
    for (k, inst) in scenario.instances.iter().enumerate() {
        for (p, v) in &inst.starts {
            parameters[k].push((p.variable().to_string(), v.clone()));
        }
    }
    for (c, v) in scenario.parameter_connections.iter().zip(resolved) {
        let list = &mut parameters[c.to.instance];
        let name = c.to.variable().to_string();
        list.retain(|(n, _)| n != &name);
        list.push((name, v.clone()));
    }
    parameters
}

/// SystemStructure.ssd; returns the number of parameter values written.
fn write_ssd(
    w: &mut Writer,
    scenario: &Scenario,
    parameters: &[Vec<(String, StartValue)>],
    sources: &[(PathBuf, String)],
) -> std::io::Result<usize> {
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
    let root = BytesStart::new("ssd:SystemStructureDescription").with_attributes([
        ("xmlns:ssd", NS_SSD),
        ("xmlns:ssc", NS_SSC),
        ("xmlns:ssv", NS_SSV),
        ("xmlns:osp", NS_OSP),
        ("version", "1.0"),
        ("name", scenario.name.as_str()),
        ("generationTool", concat!("harness ", env!("CARGO_PKG_VERSION"))),
    ]);
    open(w, root.clone())?;
    let description = scenario.description.split_whitespace().collect::<Vec<_>>().join(" ");
    let mut system = BytesStart::new("ssd:System").with_attributes([("name", scenario.name.as_str())]);
    if !description.is_empty() {
        system.push_attribute(("description", description.as_str()));
    }
    open(w, system.clone())?;
    open(w, BytesStart::new("ssd:Elements"))?;
    let mut n_parameters = 0;
    for (k, (_, source)) in sources.iter().enumerate() {
        n_parameters += write_component(w, scenario, k, source, &parameters[k])?;
    }
    close(w, &["ssd:Elements"])?;
    write_connections(w, scenario)?;
    w.write_event(Event::End(system.to_end()))?;
    write_units(w, scenario)?;
    write_experiment(w, scenario)?;
    // The root annotation names the side file.
    open(w, BytesStart::new("ssd:Annotations"))?;
    open(w, BytesStart::new("ssc:Annotation").with_attributes([("type", ANNOTATION_TYPE)]))?;
    w.create_element("vh:Scenario").with_attributes([("xmlns:vh", NS_HARVEST), ("source", SIDE_FILE)]).write_empty()?;
    close(w, &["ssc:Annotation", "ssd:Annotations"])?;
    w.write_event(Event::End(root.to_end()))?;
    Ok(n_parameters)
}

/// The component of instance `k`: its connectors, then its parameter set.
fn write_component(
    w: &mut Writer,
    scenario: &Scenario,
    k: usize,
    source: &str,
    parameters: &[(String, StartValue)],
) -> std::io::Result<usize> {
    let inst = &scenario.instances[k];
    let comp = BytesStart::new("ssd:Component").with_attributes([
        ("name", inst.name.as_str()),
        ("type", "application/x-fmu-sharedlibrary"),
        ("source", source),
    ]);
    open(w, comp.clone())?;
    // Connectors: the inputs connected and every output (what a tool
    // records); an unconnected input is left out, so that no tool sets
    // it (fmpy sets every input connector it holds).
    let connected: Vec<&str> =
        scenario.connections.iter().filter(|c| c.to.instance == k).map(|c| c.to.variable()).collect();
    open(w, BytesStart::new("ssd:Connectors"))?;
    for v in &inst.fmu.description.model_variables.variables {
        let kind = match v.causality {
            Causality::Input if connected.contains(&v.name.as_str()) => "input",
            Causality::Output if !matches!(v.kind, VariableKind::String(_)) => "output",
            _ => continue,
        };
        let unit = inst.fmu.description.real_unit(&v.name).filter(|u| !u.is_empty());
        w.create_element("ssd:Connector")
            .with_attributes([("name", v.name.as_str()), ("kind", kind)])
            .write_inner_content(|w| {
                let ty = w.create_element(ssc_type(&v.kind));
                match unit {
                    Some(u) => ty.with_attribute(("unit", u)).write_empty(),
                    None => ty.write_empty(),
                }
                .map(|_| ())
            })?;
    }
    close(w, &["ssd:Connectors"])?;
    if !parameters.is_empty() {
        write_parameters(w, parameters)?;
    }
    w.write_event(Event::End(comp.to_end()))?;
    Ok(parameters.len())
}

/// An inline parameter set named [`PARAMETER_SET`].
fn write_parameters(w: &mut Writer, parameters: &[(String, StartValue)]) -> std::io::Result<()> {
    open(w, BytesStart::new("ssd:ParameterBindings"))?;
    open(w, BytesStart::new("ssd:ParameterBinding"))?;
    open(w, BytesStart::new("ssd:ParameterValues"))?;
    open(w, BytesStart::new("ssv:ParameterSet").with_attributes([("version", "1.0"), ("name", PARAMETER_SET)]))?;
    open(w, BytesStart::new("ssv:Parameters"))?;
    for (name, value) in parameters {
        let (tag, text) = ssv_value(value);
        w.create_element("ssv:Parameter").with_attribute(("name", name.as_str())).write_inner_content(|w| {
            w.create_element(tag).with_attribute(("value", text.as_str())).write_empty().map(|_| ())
        })?;
    }
    close(
        w,
        &["ssv:Parameters", "ssv:ParameterSet", "ssd:ParameterValues", "ssd:ParameterBinding", "ssd:ParameterBindings"],
    )
}

fn write_connections(w: &mut Writer, scenario: &Scenario) -> std::io::Result<()> {
    if scenario.connections.is_empty() {
        return Ok(());
    }
    open(w, BytesStart::new("ssd:Connections"))?;
    for c in &scenario.connections {
        let (a, b) = (c.from.var_name(), c.to.var_name());
        let connection = w.create_element("ssd:Connection").with_attributes([
            ("startElement", a.instance.as_str()),
            ("startConnector", a.variable.as_str()),
            ("endElement", b.instance.as_str()),
            ("endConnector", b.variable.as_str()),
        ]);
        match c.linear {
            None => connection.write_empty()?,
            Some(l) => {
                let (factor, offset) = (format!("{:?}", l.factor), format!("{:?}", l.offset));
                connection.write_inner_content(|w| {
                    w.create_element("ssc:LinearTransformation")
                        .with_attributes([("factor", factor.as_str()), ("offset", offset.as_str())])
                        .write_empty()
                        .map(|_| ())
                })?
            }
        };
    }
    close(w, &["ssd:Connections"])
}

/// `<ssd:Units>`: every unit a connector names, with its SI exponents as the
/// FMU's UnitDefinitions give them (a unit an FMU names but does not define
/// is written by name only).
fn write_units(w: &mut Writer, scenario: &Scenario) -> std::io::Result<()> {
    let mut units: BTreeMap<String, Option<model_description::BaseUnit>> = BTreeMap::new();
    for inst in &scenario.instances {
        let md = &inst.fmu.description;
        for v in &md.model_variables.variables {
            if !matches!(v.causality, Causality::Input | Causality::Output) {
                continue;
            }
            let Some(u) = md.real_unit(&v.name).filter(|u| !u.is_empty()) else { continue };
            let base = md.unit_definition(u).and_then(|d| d.base_unit.clone());
            let known = units.entry(u.to_string()).or_default();
            if known.is_none() {
                *known = base;
            }
        }
    }
    if units.is_empty() {
        return Ok(());
    }
    open(w, BytesStart::new("ssd:Units"))?;
    for (name, base) in &units {
        let unit = w.create_element("ssc:Unit").with_attribute(("name", name.as_str()));
        unit.write_inner_content(|w| {
            let b = base.clone().unwrap_or_default();
            let mut attrs: Vec<(&str, String)> = [
                ("kg", b.kg),
                ("m", b.m),
                ("s", b.s),
                ("A", b.a),
                ("K", b.k),
                ("mol", b.mol),
                ("cd", b.cd),
                ("rad", b.rad),
            ]
            .into_iter()
            .filter(|(_, e)| *e != 0)
            .map(|(k, e)| (k, e.to_string()))
            .collect();
            if let Some(f) = b.factor {
                attrs.push(("factor", format!("{f:?}")));
            }
            if let Some(o) = b.offset {
                attrs.push(("offset", format!("{o:?}")));
            }
            w.create_element("ssc:BaseUnit")
                .with_attributes(attrs.iter().map(|(k, v)| (*k, v.as_str())))
                .write_empty()
                .map(|_| ())
        })?;
    }
    close(w, &["ssd:Units"])
}

/// The DefaultExperiment, its step in the OSP annotation.
fn write_experiment(w: &mut Writer, scenario: &Scenario) -> std::io::Result<()> {
    let e = &scenario.experiment;
    let (start, stop, step) = (format!("{:?}", e.start), format!("{:?}", e.stop), format!("{:?}", e.step));
    open(
        w,
        BytesStart::new("ssd:DefaultExperiment")
            .with_attributes([("startTime", start.as_str()), ("stopTime", stop.as_str())]),
    )?;
    open(w, BytesStart::new("ssd:Annotations"))?;
    open(w, BytesStart::new("ssc:Annotation").with_attributes([("type", "com.opensimulationplatform")]))?;
    w.create_element("osp:Algorithm").write_inner_content(|w| {
        w.create_element("osp:FixedStepAlgorithm")
            .with_attribute(("baseStepSize", step.as_str()))
            .write_empty()
            .map(|_| ())
    })?;
    close(w, &["ssc:Annotation", "ssd:Annotations", "ssd:DefaultExperiment"])
}

/// The side file of a scenario: its keys that SSP has no place for, as written.
fn side_file(file: &toml::Table, s: &Scenario) -> SideFile {
    let mut experiment = file.get("experiment").and_then(|v| v.as_table()).cloned().unwrap_or_default();
    for key in ["start", "stop", "step"] {
        experiment.remove(key);
    }
    let list = |key: &str| file.get(key).and_then(|v| v.as_array()).cloned().unwrap_or_default();
    let strings = |key: &str| list(key).iter().filter_map(|v| v.as_str().map(str::to_string)).collect::<Vec<_>>();
    let mut ledger = BTreeMap::new();
    if let Some(instances) = file.get("instances").and_then(|v| v.as_table()) {
        for (name, spec) in instances {
            if let Some(l) = spec.get("ledger") {
                ledger.insert(name.clone(), l.clone());
            }
        }
    }
    SideFile {
        description: s.description.clone(),
        experiment,
        parameter_connections: strings("parameter_connections"),
        record: strings("record"),
        record_all: file.get("record_all").and_then(|v| v.as_bool()).unwrap_or(false),
        ledger,
        bonds: list("bonds"),
        figures: list("figures"),
        uncertain: file.get("uncertain").and_then(|v| v.as_table()).cloned().unwrap_or_default().into_iter().collect(),
    }
}

/// The archive: the SSD, the FMUs, the side file.
fn write_archive(out: &Path, ssd: &[u8], sources: &[(PathBuf, String)], side: &str) -> Result<(), ExportError> {
    let write = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ExportError::Write { path, source }
    };
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(write(dir))?;
    }
    let f = std::fs::File::create(out).map_err(write(out))?;
    let mut zip = zip::ZipWriter::new(f);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .last_modified_time(zip::DateTime::default())
        .unix_permissions(0o644);
    let zip_err = |source| ExportError::Zip { path: out.to_path_buf(), source };
    let mut put = |name: &str, data: &[u8]| -> Result<(), ExportError> {
        zip.start_file(name, opts).map_err(zip_err)?;
        zip.write_all(data).map_err(write(out))
    };
    put(SSD, ssd)?;
    for (path, entry) in sources {
        let data = std::fs::read(path).map_err(|source| ExportError::Read { path: path.clone(), source })?;
        put(entry, &data)?;
    }
    put(SIDE_FILE, side.as_bytes())?;
    zip.finish().map_err(zip_err)?;
    Ok(())
}
