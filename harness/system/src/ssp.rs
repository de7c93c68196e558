//! SSP 1.0 (System Structure and Parameterization): a scenario written as an
//! `.ssp` archive that libcosim, Ecos and fmpy read (`harness export-ssp`),
//! and an `.ssp` archive of another tool read as a scenario (`harness run
//! SYSTEM.ssp`). docs/ssp.md gives the layout and what each tool does with it.
//!
//! The archive holds `SystemStructure.ssd` (one `System`: a `Component` per
//! instance with its connectors and an inline `ParameterSet` named
//! [`PARAMETER_SET`], the connections, the `DefaultExperiment` with the step
//! in the OSP annotation libcosim and Ecos read), the FMUs under `resources/`,
//! and [`SIDE_FILE`]: what SSP has no place for (bonds, figures, record,
//! ledger roles, the algorithm, the parameter connections as written).
//! Parameter connections are resolved by the master's own initialization
//! (harness_master's `Master::parameter_values`, which the caller passes in) and written as the receiving parameters'
//! values, since the tools do not run a calculated parameter into another
//! unit's parameter.

use crate::scenario::{
    err, resolve_file, ExperimentFile, InstanceFile, Overrides, Scenario, ScenarioError, ScenarioFile, StartValue,
};
use harness_host::archive::{check_entries, copy_bounded, MAX_DESCRIPTION_BYTES};
use model_description::{Causality, VariableKind};
use quick_xml::events::{BytesDecl, BytesStart, Event};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The system structure file every SSP archive has at its root.
pub const SSD: &str = "SystemStructure.ssd";
/// The parameter set every component's binding is named (Ecos initializes
/// with a set by name; libcosim takes the first).
pub const PARAMETER_SET: &str = "initialValues";
/// What SSP cannot carry, as TOML in the scenario's own keys (docs/ssp.md).
pub const SIDE_FILE: &str = "resources/org.vehicle-harvesting/scenario.toml";
/// The annotation type of the root `<ssd:Annotations>` entry naming [`SIDE_FILE`].
pub const ANNOTATION_TYPE: &str = model_description::HARVEST_TOOL;

const NS_SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
const NS_SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
const NS_SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
const NS_OSP: &str = "http://opensimulationplatform.com/SSP/OSPAnnotations";
const NS_HARVEST: &str = "https://vehicle-harvesting.org/SSP/annotations";

/// The scenario keys SSP has no place for, written beside the SSD.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SideFile {
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// The scenario's `[experiment]` as written, but for start, stop and
    /// step (the SSD's DefaultExperiment and OSP annotation carry those):
    /// read back through the scenario's own `ExperimentFile`, so its keys and
    /// their defaults are defined once.
    #[serde(default, skip_serializing_if = "toml::Table::is_empty")]
    pub experiment: toml::Table,
    /// As written in the scenario; their values at export are in the SSD's
    /// bindings, and `harness run` applies them again.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parameter_connections: Vec<String>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub record: Vec<String>,
    #[serde(default)]
    pub record_all: bool,
    /// Per instance, the ledger roles the scenario gives (the units' own
    /// roles are in their model descriptions).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub ledger: BTreeMap<String, toml::Value>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bonds: Vec<toml::Value>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub figures: Vec<toml::Value>,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub uncertain: BTreeMap<String, toml::Value>,
}

/// What an export wrote.
#[derive(Debug)]
pub struct Exported {
    pub components: usize,
    pub connections: usize,
    pub parameters: usize,
    pub fmus: Vec<String>,
}

fn xml_err(e: impl std::fmt::Display) -> String {
    format!("writing {SSD}: {e}")
}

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

/// Writes `scenario` as an SSP 1.0 archive at `out`. `resolved` holds the
/// value of each of its parameter connections, in their order, as the
/// master's initialization resolved them. The scenario's file is read again
/// for the keys that go to [`SIDE_FILE`] (bonds, figures, record, ledgers).
pub fn export(scenario: &Scenario, resolved: &[StartValue], out: &Path) -> Result<Exported, String> {
    let text = std::fs::read_to_string(&scenario.path).map_err(|e| format!("{}: {e}", scenario.path.display()))?;
    let file: toml::Table = toml::from_str(&text).map_err(|e| format!("{}: {e}", scenario.path.display()))?;
    for i in &scenario.instances {
        if i.name.is_empty() || !i.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
            return Err(format!(
                "instance '{}': an SSP component is named by it, and so is its FMU in the archive: use letters, digits, '_' and '-'",
                i.name
            ));
        }
    }
    if resolved.len() != scenario.parameter_connections.len() {
        return Err(format!(
            "{} resolved values for {} parameter connections",
            resolved.len(),
            scenario.parameter_connections.len()
        ));
    }
    // Per instance: its start values, then what its parameter connections set.
    let mut parameters: Vec<Vec<(String, StartValue)>> = vec![Vec::new(); scenario.instances.len()];
    let local = |full: &str| full.split_once('.').map_or(full.to_string(), |(_, v)| v.to_string());
    for (k, inst) in scenario.instances.iter().enumerate() {
        for (p, v) in &inst.starts {
            parameters[k].push((local(&p.name), v.clone()));
        }
    }
    for (c, v) in scenario.parameter_connections.iter().zip(resolved) {
        let list = &mut parameters[c.to.instance];
        let name = local(&c.to.name);
        list.retain(|(n, _)| n != &name);
        list.push((name, v.clone()));
    }
    // One archive entry per component, even for instances of one FMU: Ecos
    // 0.7.2 mixes up components that share a source (docs/ssp.md).
    let sources: Vec<(PathBuf, String)> =
        scenario.instances.iter().map(|i| (i.fmu_path.clone(), format!("resources/{}.fmu", i.name))).collect();
    let source_of: Vec<String> = sources.iter().map(|(_, e)| e.clone()).collect();

    let mut w = quick_xml::Writer::new_with_indent(Vec::new(), b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None))).map_err(xml_err)?;
    let root = BytesStart::new("ssd:SystemStructureDescription").with_attributes([
        ("xmlns:ssd", NS_SSD),
        ("xmlns:ssc", NS_SSC),
        ("xmlns:ssv", NS_SSV),
        ("xmlns:osp", NS_OSP),
        ("version", "1.0"),
        ("name", scenario.name.as_str()),
        ("generationTool", concat!("harness ", env!("CARGO_PKG_VERSION"))),
    ]);
    w.write_event(Event::Start(root.clone())).map_err(xml_err)?;
    let description = scenario.description.split_whitespace().collect::<Vec<_>>().join(" ");
    let mut system = BytesStart::new("ssd:System").with_attributes([("name", scenario.name.as_str())]);
    if !description.is_empty() {
        system.push_attribute(("description", description.as_str()));
    }
    w.write_event(Event::Start(system.clone())).map_err(xml_err)?;
    w.write_event(Event::Start(BytesStart::new("ssd:Elements"))).map_err(xml_err)?;
    let mut n_parameters = 0;
    for (k, inst) in scenario.instances.iter().enumerate() {
        let comp = BytesStart::new("ssd:Component").with_attributes([
            ("name", inst.name.as_str()),
            ("type", "application/x-fmu-sharedlibrary"),
            ("source", source_of[k].as_str()),
        ]);
        w.write_event(Event::Start(comp.clone())).map_err(xml_err)?;
        // Connectors: the inputs connected and every output (what a tool
        // records); an unconnected input is left out, so that no tool sets
        // it (fmpy sets every input connector it holds).
        let connected: Vec<&str> = scenario
            .connections
            .iter()
            .filter(|c| c.to.instance == k)
            .map(|c| c.to.name.split_once('.').map_or("", |(_, v)| v))
            .collect();
        w.write_event(Event::Start(BytesStart::new("ssd:Connectors"))).map_err(xml_err)?;
        for v in &inst.fmu.description.model_variables.variables {
            let kind = match v.causality {
                Causality::Input if connected.contains(&v.name.as_str()) => "input",
                Causality::Output if !matches!(v.kind, VariableKind::String(_)) => "output",
                _ => continue,
            };
            w.create_element("ssd:Connector")
                .with_attributes([("name", v.name.as_str()), ("kind", kind)])
                .write_inner_content(|w| w.create_element(ssc_type(&v.kind)).write_empty().map(|_| ()))
                .map_err(xml_err)?;
        }
        w.write_event(Event::End(BytesStart::new("ssd:Connectors").to_end())).map_err(xml_err)?;
        if !parameters[k].is_empty() {
            w.write_event(Event::Start(BytesStart::new("ssd:ParameterBindings"))).map_err(xml_err)?;
            w.write_event(Event::Start(BytesStart::new("ssd:ParameterBinding"))).map_err(xml_err)?;
            w.write_event(Event::Start(BytesStart::new("ssd:ParameterValues"))).map_err(xml_err)?;
            let set =
                BytesStart::new("ssv:ParameterSet").with_attributes([("version", "1.0"), ("name", PARAMETER_SET)]);
            w.write_event(Event::Start(set.clone())).map_err(xml_err)?;
            w.write_event(Event::Start(BytesStart::new("ssv:Parameters"))).map_err(xml_err)?;
            for (name, value) in &parameters[k] {
                let (tag, text) = ssv_value(value);
                w.create_element("ssv:Parameter")
                    .with_attribute(("name", name.as_str()))
                    .write_inner_content(|w| {
                        w.create_element(tag).with_attribute(("value", text.as_str())).write_empty().map(|_| ())
                    })
                    .map_err(xml_err)?;
                n_parameters += 1;
            }
            for tag in [
                "ssv:Parameters",
                "ssv:ParameterSet",
                "ssd:ParameterValues",
                "ssd:ParameterBinding",
                "ssd:ParameterBindings",
            ] {
                w.write_event(Event::End(BytesStart::new(tag).to_end())).map_err(xml_err)?;
            }
        }
        w.write_event(Event::End(comp.to_end())).map_err(xml_err)?;
    }
    w.write_event(Event::End(BytesStart::new("ssd:Elements").to_end())).map_err(xml_err)?;
    if !scenario.connections.is_empty() {
        w.write_event(Event::Start(BytesStart::new("ssd:Connections"))).map_err(xml_err)?;
        for c in &scenario.connections {
            let (a_inst, a_var) = c.from.name.split_once('.').unwrap_or_default();
            let (b_inst, b_var) = c.to.name.split_once('.').unwrap_or_default();
            w.create_element("ssd:Connection")
                .with_attributes([
                    ("startElement", a_inst),
                    ("startConnector", a_var),
                    ("endElement", b_inst),
                    ("endConnector", b_var),
                ])
                .write_empty()
                .map_err(xml_err)?;
        }
        w.write_event(Event::End(BytesStart::new("ssd:Connections").to_end())).map_err(xml_err)?;
    }
    w.write_event(Event::End(system.to_end())).map_err(xml_err)?;
    let e = &scenario.experiment;
    let (start, stop, step) = (format!("{:?}", e.start), format!("{:?}", e.stop), format!("{:?}", e.step));
    w.write_event(Event::Start(
        BytesStart::new("ssd:DefaultExperiment")
            .with_attributes([("startTime", start.as_str()), ("stopTime", stop.as_str())]),
    ))
    .map_err(xml_err)?;
    w.write_event(Event::Start(BytesStart::new("ssd:Annotations"))).map_err(xml_err)?;
    w.write_event(Event::Start(
        BytesStart::new("ssc:Annotation").with_attributes([("type", "com.opensimulationplatform")]),
    ))
    .map_err(xml_err)?;
    w.create_element("osp:Algorithm")
        .write_inner_content(|w| {
            w.create_element("osp:FixedStepAlgorithm")
                .with_attribute(("baseStepSize", step.as_str()))
                .write_empty()
                .map(|_| ())
        })
        .map_err(xml_err)?;
    for tag in ["ssc:Annotation", "ssd:Annotations", "ssd:DefaultExperiment"] {
        w.write_event(Event::End(BytesStart::new(tag).to_end())).map_err(xml_err)?;
    }
    // The root annotation names the side file.
    w.write_event(Event::Start(BytesStart::new("ssd:Annotations"))).map_err(xml_err)?;
    w.write_event(Event::Start(BytesStart::new("ssc:Annotation").with_attributes([("type", ANNOTATION_TYPE)])))
        .map_err(xml_err)?;
    w.create_element("vh:Scenario")
        .with_attributes([("xmlns:vh", NS_HARVEST), ("source", SIDE_FILE)])
        .write_empty()
        .map_err(xml_err)?;
    for tag in ["ssc:Annotation", "ssd:Annotations"] {
        w.write_event(Event::End(BytesStart::new(tag).to_end())).map_err(xml_err)?;
    }
    w.write_event(Event::End(root.to_end())).map_err(xml_err)?;
    let mut ssd = w.into_inner();
    ssd.push(b'\n');

    let side = side_file(&file, scenario)?;
    let side_text = format!(
        "# What SSP cannot carry of scenario {}: bonds, figures, record, ledger roles,\n# the algorithm (docs/ssp.md). `harness run` on the archive reads it back.\n{}",
        scenario.path.display(),
        toml::to_string(&side).map_err(|e| format!("writing {SIDE_FILE}: {e}"))?
    );

    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let f = std::fs::File::create(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut zip = zip::ZipWriter::new(f);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .last_modified_time(zip::DateTime::default())
        .unix_permissions(0o644);
    let mut put = |name: &str, data: &[u8]| -> Result<(), String> {
        zip.start_file(name, opts).map_err(|e| format!("{}: {e}", out.display()))?;
        zip.write_all(data).map_err(|e| format!("{}: {e}", out.display()))
    };
    put(SSD, &ssd)?;
    for (path, entry) in &sources {
        let data = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
        put(entry, &data)?;
    }
    put(SIDE_FILE, side_text.as_bytes())?;
    zip.finish().map_err(|e| format!("{}: {e}", out.display()))?;
    Ok(Exported {
        components: scenario.instances.len(),
        connections: scenario.connections.len(),
        parameters: n_parameters,
        fmus: sources.into_iter().map(|(_, e)| e).collect(),
    })
}

/// The side file of a scenario: its keys that SSP has no place for, as written.
fn side_file(file: &toml::Table, s: &Scenario) -> Result<SideFile, String> {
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
    Ok(SideFile {
        description: s.description.clone(),
        experiment,
        parameter_connections: strings("parameter_connections"),
        record: strings("record"),
        record_all: file.get("record_all").and_then(|v| v.as_bool()).unwrap_or(false),
        ledger,
        bonds: list("bonds"),
        figures: list("figures"),
        uncertain: file.get("uncertain").and_then(|v| v.as_table()).cloned().unwrap_or_default().into_iter().collect(),
    })
}

/// An element of the SSD, namespace prefixes dropped (a hand-written SSD may
/// bind any prefix, or none).
#[derive(Debug, Default)]
struct El {
    name: String,
    attrs: Vec<(String, String)>,
    children: Vec<El>,
    line: usize,
}

impl El {
    fn attr(&self, name: &str) -> Option<&str> {
        self.attrs.iter().find(|(k, _)| k == name).map(|(_, v)| v.as_str())
    }
    fn child(&self, name: &str) -> Option<&El> {
        self.children.iter().find(|c| c.name == name)
    }
    fn all<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a El> + 'a {
        self.children.iter().filter(move |c| c.name == name)
    }
}

fn local(name: &str) -> String {
    name.rsplit_once(':').map_or(name.to_string(), |(_, l)| l.to_string())
}

/// Reads an XML document into [`El`]s; an error names the line.
fn parse_xml(text: &str) -> Result<El, String> {
    let mut r = quick_xml::Reader::from_str(text);
    r.config_mut().expand_empty_elements = true;
    let line_at = |pos: u64| text[..(pos as usize).min(text.len())].matches('\n').count() + 1;
    let mut stack: Vec<El> = vec![El::default()];
    loop {
        let pos = r.buffer_position();
        match r.read_event() {
            Ok(Event::Start(e)) => {
                let mut el = El { name: local(e.name().as_ref()), line: line_at(pos), ..Default::default() };
                for a in e.attributes() {
                    let a = a.map_err(|x| format!("line {}: {x}", line_at(pos)))?;
                    let key = local(a.key.as_ref());
                    if a.key.as_ref().starts_with("xmlns") {
                        continue;
                    }
                    let value = a
                        .normalized_value(quick_xml::XmlVersion::Implicit1_0)
                        .map_err(|x| format!("line {}: {x}", line_at(pos)))?;
                    el.attrs.push((key, value.into_owned()));
                }
                stack.push(el);
            }
            Ok(Event::End(_)) => {
                let el = stack.pop().expect("the reader checks that end tags match");
                stack.last_mut().ok_or("unbalanced")?.children.push(el);
            }
            Ok(Event::Eof) => break,
            Ok(_) => {}
            Err(e) => return Err(format!("line {}: {e}", line_at(r.error_position()))),
        }
    }
    let mut top = stack.pop().filter(|_| stack.is_empty()).ok_or("the document ends inside an element")?;
    top.children.pop().ok_or_else(|| "no root element".to_string())
}

/// The folder an SSP archive is extracted to, kept while its scenario lives.
pub type Extracted = std::sync::Arc<tempfile::TempDir>;

/// Reads an SSP archive (ours or another tool's) as a scenario: its
/// components, connections, parameter bindings (inline or `.ssv`) and
/// default experiment; [`SIDE_FILE`], when there, adds bonds, figures,
/// record, ledgers and the algorithm. What the harness cannot run (nested
/// systems, connections through a system's own connectors, transformations)
/// is refused with the element and its line.
pub fn load(path: &Path, overrides: &Overrides) -> Result<Scenario, ScenarioError> {
    let at = |entry: &str, line: usize| {
        if line > 0 {
            format!("{SSD} line {line}: {entry}")
        } else {
            format!("{SSD}: {entry}")
        }
    };
    let f = std::fs::File::open(path).map_err(|e| err(path, "file", format!("cannot read: {e}")))?;
    let mut archive =
        zip::ZipArchive::new(f).map_err(|e| err(path, "file", format!("not an SSP archive (ZIP): {e}")))?;
    check_entries(path, &mut archive).map_err(|e| err(path, "archive", e.to_string()))?;
    let dir = tempfile::Builder::new()
        .prefix(&harness_host::cleanup::temp_prefix(std::process::id()))
        .tempdir()
        .map_err(|e| err(path, "archive", format!("a temporary folder: {e}")))?;
    let read_text = |archive: &mut zip::ZipArchive<std::fs::File>, name: &str| -> Result<String, ScenarioError> {
        let mut entry = archive.by_name(name).map_err(|_| err(path, name, "is not in the archive"))?;
        if entry.size() > MAX_DESCRIPTION_BYTES {
            return Err(err(path, name, format!("has {} bytes; the limit is {MAX_DESCRIPTION_BYTES}", entry.size())));
        }
        let mut bytes = Vec::new();
        copy_bounded(&mut entry, &mut bytes).map_err(|e| err(path, name, e))?;
        String::from_utf8(bytes).map_err(|e| err(path, name, format!("not UTF-8: {e}")))
    };
    let ssd_text = read_text(&mut archive, SSD)?;
    let root = parse_xml(&ssd_text).map_err(|e| err(path, SSD, e))?;
    if root.name != "SystemStructureDescription" {
        return Err(err(
            path,
            SSD,
            format!("the root element is <{}>, not <ssd:SystemStructureDescription>", root.name),
        ));
    }
    let system = root.child("System").ok_or_else(|| err(path, SSD, "has no <ssd:System>"))?;
    if let Some(c) = system.child("Connectors").and_then(|c| c.children.first()) {
        return Err(err(
            path,
            at("System/Connectors", c.line),
            "the system has connectors of its own (inputs or outputs of the whole system); the harness runs closed systems: connect them to a source unit",
        ));
    }
    let elements =
        system.child("Elements").ok_or_else(|| err(path, at("System", system.line), "has no <ssd:Elements>"))?;
    let mut instances = BTreeMap::new();
    for comp in &elements.children {
        if comp.name != "Component" {
            return Err(err(
                path,
                at(&format!("Elements/{}", comp.name), comp.line),
                "only components (FMUs) are run: nested systems and signal dictionaries are not",
            ));
        }
        let name = comp.attr("name").ok_or_else(|| err(path, at("Component", comp.line), "has no name"))?;
        let entry = format!("Component '{name}'");
        if name.contains('.') {
            return Err(err(
                path,
                at(&entry, comp.line),
                "a '.' in a component name cannot be told from one in its connectors",
            ));
        }
        if let Some(t) = comp.attr("type").filter(|t| *t != "application/x-fmu-sharedlibrary") {
            return Err(err(
                path,
                at(&entry, comp.line),
                format!("type \"{t}\": only FMUs (application/x-fmu-sharedlibrary) are run"),
            ));
        }
        let source = comp.attr("source").ok_or_else(|| err(path, at(&entry, comp.line), "has no source"))?;
        if source.contains("://") {
            return Err(err(
                path,
                at(&entry, comp.line),
                format!("source \"{source}\": only FMUs inside the archive are run"),
            ));
        }
        let source = source.trim_start_matches("./");
        if harness_host::archive::entry_path_problem(source).is_some() {
            return Err(err(path, at(&entry, comp.line), format!("source \"{source}\" is outside the archive")));
        }
        let fmu_path = dir.path().join(source);
        if !fmu_path.exists() {
            let mut e = archive
                .by_name(source)
                .map_err(|_| err(path, at(&entry, comp.line), format!("source \"{source}\" is not in the archive")))?;
            if let Some(parent) = fmu_path.parent() {
                std::fs::create_dir_all(parent).map_err(|x| err(path, &entry, x.to_string()))?;
            }
            let mut out = std::fs::File::create(&fmu_path).map_err(|x| err(path, &entry, x.to_string()))?;
            copy_bounded(&mut e, &mut out).map_err(|x| err(path, at(&entry, comp.line), format!("{source} {x}")))?;
        }
        // Parameter bindings, in order: inline ParameterValues or an .ssv file.
        let mut parameters = BTreeMap::new();
        for binding in comp.child("ParameterBindings").into_iter().flat_map(|b| b.all("ParameterBinding")) {
            if let Some(prefix) = binding.attr("prefix").filter(|p| !p.is_empty()) {
                return Err(err(
                    path,
                    at(&entry, binding.line),
                    format!("a ParameterBinding with prefix=\"{prefix}\" is not supported: name the parameters as the FMU does"),
                ));
            }
            let ssv_doc;
            let set = match (binding.child("ParameterValues"), binding.attr("source")) {
                (Some(values), _) => values.child("ParameterSet"),
                (None, Some(src)) => {
                    if src.contains("://") || harness_host::archive::entry_path_problem(src).is_some() {
                        return Err(err(
                            path,
                            at(&entry, binding.line),
                            format!("binding source \"{src}\" is not in the archive"),
                        ));
                    }
                    let text = read_text(&mut archive, src.trim_start_matches("./"))?;
                    ssv_doc = parse_xml(&text).map_err(|e| err(path, src, e))?;
                    (ssv_doc.name == "ParameterSet").then_some(&ssv_doc)
                }
                (None, None) => None,
            };
            let set = set.ok_or_else(|| {
                err(
                    path,
                    at(&entry, binding.line),
                    "a ParameterBinding without a ParameterSet (inline or in an .ssv file)",
                )
            })?;
            if binding.child("ParameterMapping").is_some() {
                return Err(err(path, at(&entry, binding.line), "parameter mappings (.ssm) are not supported"));
            }
            for p in set.child("Parameters").into_iter().flat_map(|p| p.all("Parameter")) {
                let pname = p.attr("name").ok_or_else(|| err(path, at(&entry, p.line), "a Parameter has no name"))?;
                let var = pname.to_string();
                let value = p
                    .children
                    .first()
                    .ok_or_else(|| err(path, at(&format!("{entry}: parameter {pname}"), p.line), "has no value"))?;
                let text = value.attr("value").ok_or_else(|| {
                    err(path, at(&format!("{entry}: parameter {pname}"), value.line), "has no value attribute")
                })?;
                let bad = |what: &str| {
                    err(
                        path,
                        at(&format!("{entry}: parameter {pname}"), value.line),
                        format!("\"{text}\" is not {what}"),
                    )
                };
                let v = match value.name.as_str() {
                    "Real" => toml::Value::Float(text.trim().parse().map_err(|_| bad("a Real"))?),
                    "Integer" => toml::Value::Integer(text.trim().parse().map_err(|_| bad("an Integer"))?),
                    "Boolean" => toml::Value::Boolean(match text.trim() {
                        "true" | "1" => true,
                        "false" | "0" => false,
                        _ => return Err(bad("a Boolean (true, false, 1, 0)")),
                    }),
                    // An Enumeration's value is its item's name, resolved by the variable.
                    "String" | "Enumeration" => toml::Value::String(text.to_string()),
                    other => {
                        return Err(err(
                            path,
                            at(&format!("{entry}: parameter {pname}"), value.line),
                            format!("a <{other}> value is not supported (Real, Integer, Boolean, String, Enumeration)"),
                        ))
                    }
                };
                parameters.insert(var, v);
            }
        }
        let spec = InstanceFile { fmu: fmu_path.display().to_string(), parameters, ledger: None };
        if instances.insert(name.to_string(), spec).is_some() {
            return Err(err(path, at(&entry, comp.line), "two components have this name"));
        }
    }
    let mut connections = Vec::new();
    for c in system.child("Connections").into_iter().flat_map(|c| c.all("Connection")) {
        let get = |k: &str| c.attr(k).ok_or_else(|| err(path, at("Connection", c.line), format!("has no {k}")));
        let (a, ac, b, bc) = (get("startElement"), get("startConnector")?, get("endElement"), get("endConnector")?);
        let (a, b) = match (a, b) {
            (Ok(a), Ok(b)) => (a, b),
            _ => {
                return Err(err(
                    path,
                    at(&format!("Connection {ac} -> {bc}"), c.line),
                    "connects a connector of the system itself (no startElement or endElement); the harness runs closed systems",
                ))
            }
        };
        if c.children.iter().any(|t| t.name.ends_with("Transformation")) {
            return Err(err(
                path,
                at(&format!("Connection {a}.{ac} -> {b}.{bc}"), c.line),
                "a connection with a transformation is not supported (the harness copies values as they are)",
            ));
        }
        connections.push(format!("{a}.{ac} -> {b}.{bc}"));
    }
    let ex = root.child("DefaultExperiment");
    let time = |k: &str| -> Result<Option<f64>, ScenarioError> {
        ex.and_then(|e| e.attr(k))
            .map(|t| {
                t.trim().parse::<f64>().map_err(|_| {
                    err(
                        path,
                        at(&format!("DefaultExperiment {k}"), ex.map_or(0, |e| e.line)),
                        format!("\"{t}\" is not a number"),
                    )
                })
            })
            .transpose()
    };
    let step = ex
        .and_then(|e| e.child("Annotations"))
        .into_iter()
        .flat_map(|a| a.all("Annotation"))
        .filter_map(|a| a.child("Algorithm")?.child("FixedStepAlgorithm")?.attr("baseStepSize"))
        .next()
        .map(|t| t.trim().parse::<f64>().map_err(|_| err(path, SSD, format!("baseStepSize \"{t}\" is not a number"))))
        .transpose()?;
    let start = time("startTime")?.unwrap_or(0.0);
    let stop = match (time("stopTime")?, overrides.stop) {
        (_, Some(s)) | (Some(s), None) => s,
        (None, None) => return Err(err(path, at("DefaultExperiment", 0), "no stopTime: give --stop SECONDS")),
    };
    let step = match (step, overrides.step) {
        (_, Some(h)) | (Some(h), None) => h,
        (None, None) => {
            return Err(err(
                path,
                at("DefaultExperiment", 0),
                "no step (the OSP annotation osp:FixedStepAlgorithm baseStepSize): give --step SECONDS",
            ))
        }
    };
    let mut file = ScenarioFile {
        description: String::new(),
        experiment: ExperimentFile::fixed(start, stop, step),
        instances,
        connections,
        parameter_connections: Vec::new(),
        bonds: Vec::new(),
        record: Vec::new(),
        record_all: true,
        figures: Vec::new(),
        uncertain: BTreeMap::new(),
    };
    // Ours: what SSP could not carry.
    let side_named = root
        .child("Annotations")
        .into_iter()
        .flat_map(|a| a.all("Annotation"))
        .filter(|a| a.attr("type") == Some(ANNOTATION_TYPE))
        .find_map(|a| Some(a.child("Scenario")?.attr("source")?.to_string()));
    if let Some(side_path) = side_named {
        let text = read_text(&mut archive, &side_path)?;
        let side: SideFile = toml::from_str(&text).map_err(|e| err(path, &side_path, e.message().to_string()))?;
        apply_side(path, &side_path, &mut file, side)?;
    }
    let extracted: Extracted = std::sync::Arc::new(dir);
    let mut s = resolve_file(path, file, overrides)?;
    s.extracted = Some(extracted);
    Ok(s)
}

fn apply_side(path: &Path, entry: &str, file: &mut ScenarioFile, side: SideFile) -> Result<(), ScenarioError> {
    let bad = |e: toml::de::Error| err(path, entry, e.message().to_string());
    file.description = side.description;
    // The SSD's start, stop and step, the side file's other keys.
    let mut experiment = side.experiment;
    let e = &file.experiment;
    for (key, value) in [("start", e.start), ("stop", e.stop), ("step", e.step)] {
        experiment.insert(key.into(), toml::Value::Float(value));
    }
    file.experiment = toml::Value::Table(experiment).try_into().map_err(bad)?;
    file.parameter_connections = side.parameter_connections;
    file.record = side.record;
    file.record_all = side.record_all;
    for (name, l) in side.ledger {
        let inst = file
            .instances
            .get_mut(&name)
            .ok_or_else(|| err(path, entry, format!("ledger of '{name}', which is no component of the SSD")))?;
        inst.ledger = Some(l.try_into().map_err(bad)?);
    }
    file.bonds = side.bonds.into_iter().map(|b| b.try_into()).collect::<Result<_, _>>().map_err(bad)?;
    file.figures = side.figures.into_iter().map(|b| b.try_into()).collect::<Result<_, _>>().map_err(bad)?;
    file.uncertain =
        side.uncertain.into_iter().map(|(k, v)| v.try_into().map(|b| (k, b))).collect::<Result<_, _>>().map_err(bad)?;
    Ok(())
}
