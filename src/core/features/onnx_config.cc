#include <sstream>
#include <stdexcept>

#include "air_hloc/features/onnx_features.h"
#include "air_hloc/util/text_parse.h"

namespace air_hloc {
namespace {

bool ParseList(const std::string& value, std::vector<double>* out) {
  out->clear();
  std::stringstream s(value);
  std::string item;
  while (std::getline(s, item, ',')) {
    double v;
    if (!ParseDouble(item, &v)) return false;
    out->push_back(v);
  }
  return !out->empty();
}

std::string List(const std::vector<double>& values) {
  std::ostringstream s;
  s.precision(17);
  for (size_t i = 0; i < values.size(); ++i) s << (i ? "," : "") << values[i];
  return s.str();
}

}  // namespace

bool OnnxConfig::FromText(const std::string& text, OnnxConfig* config, std::string* error) {
  OnnxConfig c;
  const std::vector<std::string> lines = SplitLines(text);
  for (size_t i = 0; i < lines.size(); ++i) {
    if (IsBlankOrComment(lines[i])) continue;
    const std::string where = "ONNX config line " + std::to_string(i + 1) + ": ";
    const size_t eq = lines[i].find('=');
    if (eq == std::string::npos) {
      *error = where + "expected key=value, got '" + lines[i] + "'";
      return false;
    }
    const std::vector<std::string> key_tokens = SplitWhitespace(lines[i].substr(0, eq));
    const std::vector<std::string> value_tokens = SplitWhitespace(lines[i].substr(eq + 1));
    const std::string key = key_tokens.size() == 1 ? key_tokens[0] : "";
    const std::string value = value_tokens.size() == 1 ? value_tokens[0] : "";
    bool ok = !key.empty() && !value.empty();
    if (!ok) {
    } else if (key == "input_width") {
      ok = ParseInt(value, &c.input_width);
    } else if (key == "input_height") {
      ok = ParseInt(value, &c.input_height);
    } else if (key == "color") {
      c.color = value;
    } else if (key == "scale") {
      ok = ParseDouble(value, &c.scale);
    } else if (key == "mean") {
      ok = ParseList(value, &c.mean);
    } else if (key == "std") {
      ok = ParseList(value, &c.std);
    } else if (key == "scores") {
      c.scores = value;
    } else if (key == "descriptors") {
      c.descriptors = value;
    } else if (key == "keypoints") {
      c.keypoints = value;
    } else if (key == "descriptor_layout") {
      c.descriptor_layout = value;
    } else if (key == "output") {
      c.output = value;
    } else if (key == "cell") {
      ok = ParseInt(value, &c.cell);
    } else if (key == "nms_radius") {
      ok = ParseInt(value, &c.nms_radius);
    } else if (key == "border") {
      ok = ParseInt(value, &c.border);
    } else if (key == "max_keypoints") {
      ok = ParseInt(value, &c.max_keypoints);
    } else if (key == "threshold") {
      ok = ParseDouble(value, &c.threshold);
    } else {
      *error = where + "unknown key '" + key + "'";
      return false;
    }
    if (!ok) {
      *error = where + "bad value in '" + lines[i] + "'";
      return false;
    }
  }
  try {
    c.Check();
  } catch (const std::invalid_argument& e) {
    *error = e.what();
    return false;
  }
  *config = c;
  return true;
}

std::string OnnxConfig::ToText() const {
  std::ostringstream s;
  s.precision(17);
  s << "input_width=" << input_width << "\ninput_height=" << input_height << "\ncolor=" << color
    << "\nscale=" << scale << "\nmean=" << List(mean) << "\nstd=" << List(std)
    << "\nscores=" << scores << "\ndescriptors=" << descriptors << "\nkeypoints=" << keypoints
    << "\ndescriptor_layout=" << descriptor_layout << "\noutput=" << output << "\ncell=" << cell
    << "\nnms_radius=" << nms_radius << "\nborder=" << border << "\nmax_keypoints=" << max_keypoints
    << "\nthreshold=" << threshold << "\n";
  return s.str();
}

void OnnxConfig::Check() const {
  if (input_width < 8 || input_height < 8)
    throw std::invalid_argument("OnnxConfig: input_width and input_height must be >= 8");
  if (color != "gray" && color != "rgb" && color != "bgr")
    throw std::invalid_argument("OnnxConfig: color must be gray, rgb or bgr");
  const size_t channels = color == "gray" ? 1 : 3;
  if ((mean.size() != 1 && mean.size() != channels) || (std.size() != 1 && std.size() != channels))
    throw std::invalid_argument("OnnxConfig: mean and std need 1 or one value per channel");
  for (double v : std) {
    if (!(v > 0)) throw std::invalid_argument("OnnxConfig: std values must be > 0");
  }
  if (!(scale > 0)) throw std::invalid_argument("OnnxConfig: scale must be > 0");
  if (descriptor_layout != "nd" && descriptor_layout != "dn")
    throw std::invalid_argument("OnnxConfig: descriptor_layout must be nd or dn");
  if (cell < 1) throw std::invalid_argument("OnnxConfig: cell must be >= 1");
  if (nms_radius < 0 || border < 0)
    throw std::invalid_argument("OnnxConfig: nms_radius and border must be >= 0");
  if (max_keypoints < 1) throw std::invalid_argument("OnnxConfig: max_keypoints must be >= 1");
  if (!(threshold >= 0)) throw std::invalid_argument("OnnxConfig: threshold must be >= 0");
}

}  // namespace air_hloc
