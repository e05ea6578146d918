#include "ViewerWidgets.h"

namespace voxlens {
namespace {

constexpr float kStatusPaddingY = 4.0f;

/// The toolbar's items in order: a button per tool, the view menu, and the separation toggle.
struct ToolbarItem {
  std::string label;
  bool checkbox = false;
};

std::vector<ToolbarItem> toolbarItems() {
  std::vector<ToolbarItem> items;
  for (const auto& [name, does] : ViewerSession::toolHelp()) items.push_back({name});
  items.push_back({"view"});
  items.push_back({"separate touching objects", true});
  return items;
}

/// An item's width in ImGui's default font (the font of every frame).
float itemWidth(const ToolbarItem& item) {
  const ImGuiStyle& style = ImGui::GetStyle();
  const ImFont* font = ImGui::GetIO().Fonts->Fonts[0];
  const float text = font->CalcTextSizeA(font->FontSize, FLT_MAX, 0.0f, item.label.c_str()).x;
  if (!item.checkbox) return text + 2.0f * style.FramePadding.x;
  return font->FontSize + 2.0f * style.FramePadding.y + style.ItemInnerSpacing.x + text;  // the box, then its label
}

/// The toolbar: its items in the layout's rows; the current tool in orange.
void drawToolbar(ViewerSession& session, const WidgetSend& send, const WindowLayout& layout) {
  ImGui::SetNextWindowPos(ImVec2(0, 0));
  ImGui::SetNextWindowSize(ImVec2(float(layout.width), float(layout.toolbarHeight)));
  ImGui::Begin("toolbar", nullptr, ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoSavedSettings);
  const std::vector<ToolbarItem> items = toolbarItems();
  for (size_t i = 0; i < items.size(); ++i) {
    if (i > 0 && !std::binary_search(layout.toolbarRowStarts.begin(), layout.toolbarRowStarts.end(), i)) ImGui::SameLine();
    const std::string& label = items[i].label;
    if (items[i].checkbox) {
      bool separating = session.separating();
      if (ImGui::Checkbox(label.c_str(), &separating)) send(input::Separate{separating});
    } else if (label == "view") {
      if (ImGui::Button("view")) ImGui::OpenPopup("view");
    } else {
      const bool current = toolName(session.tool()) == label;
      if (current) ImGui::PushStyleColor(ImGuiCol_Button, ImVec4(0.8f, 0.45f, 0.1f, 1.0f));
      if (ImGui::Button(label.c_str())) send(input::ChooseTool{*toolNamed(label)});
      if (current) ImGui::PopStyleColor();
    }
  }
  // The view options: which panels show, what the second view shows, the slice view, stereo,
  // the probe's radius.
  if (ImGui::BeginPopup("view")) {
    for (const std::string& name : ViewerSession::panelNames()) {
      bool shown = session.panelShown(name);
      if (ImGui::Checkbox(name.c_str(), &shown)) send(input::Panel{name, shown});
    }
    ImGui::Separator();
    ImGui::TextUnformatted("second view:");
    for (const char* shows : {"off", "erased", "selected"}) {
      ImGui::SameLine();
      if (ImGui::RadioButton(shows, session.secondView() == shows)) send(input::SecondView{shows});
    }
    bool linked = session.secondLinked();
    if (ImGui::Checkbox("second view follows the main camera", &linked)) send(input::LinkSecondView{linked});
    bool slice = session.sliceView(), stereo = session.stereo();
    if (ImGui::Checkbox("slice through the focus (S)", &slice)) send(input::Key{"s"});
    if (ImGui::Checkbox("stereo pair (3)", &stereo)) send(input::Key{"3"});
    float radius = float(session.probeRadius());
    ImGui::SetNextItemWidth(160.0f);
    if (ImGui::SliderFloat("probe radius (shift+click)", &radius, 0.5f, 50.0f, "%.1f mm", ImGuiSliderFlags_Logarithmic))
      send(input::ProbeRadius{radius});
    ImGui::EndPopup();
  }
  ImGui::End();
}

/// The rulers over the main view (under the panels): a line between the two points, its
/// length in mm at its middle; the first point of the one being placed as a dot. Hidden in
/// stereo, whose eyes are not the main camera's view.
void drawRulers(const ViewerSession& session, const WindowLayout& layout) {
  if (session.stereo()) return;
  ImDrawList* draw = ImGui::GetBackgroundDrawList();
  const auto screen = [&](const openvdb::Vec3d& world) {
    const openvdb::Vec2d at = session.camera().project(world, layout.width, layout.height);
    return ImVec2(float(at.x()), float(at.y()) + float(layout.toolbarHeight));
  };
  const ImU32 yellow = IM_COL32(255, 220, 40, 255);
  for (const Ruler& ruler : session.rulers()) {
    const ImVec2 a = screen(ruler.a), b = screen(ruler.b);
    draw->AddLine(a, b, yellow, 2.0f);
    draw->AddCircleFilled(a, 3.0f, yellow);
    draw->AddCircleFilled(b, 3.0f, yellow);
    char label[32];
    std::snprintf(label, sizeof label, "%.1f mm", ruler.lengthMm());
    const ImVec2 middle((a.x + b.x) / 2.0f + 6.0f, (a.y + b.y) / 2.0f - 16.0f);
    const ImVec2 size = ImGui::CalcTextSize(label);
    draw->AddRectFilled(ImVec2(middle.x - 2, middle.y - 1), ImVec2(middle.x + size.x + 2, middle.y + size.y + 1), IM_COL32(0, 0, 0, 170));
    draw->AddText(middle, yellow, label);
  }
  if (const auto& start = session.rulerStart()) draw->AddCircleFilled(screen(*start), 4.0f, yellow);
}

/// The transfer-function panel, top left (collapsible): the histogram of the scan's values with
/// the transfer function over it (bars in its colours, its opacity as a line) and the brush
/// range shaded, the range slider under it, then the preset strip (click: animated transition;
/// drag the slider: in-between presets). Returns the panel's bottom edge.
float drawTransferPanel(ViewerSession& session, const WidgetSend& send, int toolbarHeight) {
  if (!session.panelShown("transfer-function")) return float(toolbarHeight);
  constexpr float kPlotWidth = 240.0f, kPlotHeight = 40.0f;
  ImGui::SetNextWindowPos(ImVec2(4, float(toolbarHeight + 4)), ImGuiCond_Always);
  const bool open = ImGui::Begin("transfer function", nullptr, ImGuiWindowFlags_NoSavedSettings | ImGuiWindowFlags_AlwaysAutoResize |
                                                                   ImGuiWindowFlags_NoMove);
  if (open) {
    const VolumeInfo& info = session.info();
    const float lo = info.valueMin, hi = std::max(info.valueMax, info.valueMin + 1e-6f);
    const TransferFunction tf = session.transferFunction();
    const ImVec2 at = ImGui::GetCursorScreenPos();
    const float plotWidth = kPlotWidth;
    ImDrawList* draw = ImGui::GetWindowDrawList();
    draw->AddRectFilled(at, ImVec2(at.x + plotWidth, at.y + kPlotHeight), IM_COL32(20, 20, 24, 255));
    auto xOf = [&](float value) { return at.x + plotWidth * (value - lo) / (hi - lo); };
    const auto [brushLo, brushHi] = session.brushRange();
    draw->AddRectFilled(ImVec2(xOf(std::max(brushLo, lo)), at.y), ImVec2(xOf(std::min(brushHi, hi)), at.y + kPlotHeight),
                        IM_COL32(90, 90, 120, 110));
    const Histogram& histogram = info.histogram;
    double peak = 0.0;
    for (auto count : histogram.counts) peak = std::max(peak, std::log1p(double(count)));
    // Bars on a log scale (air dwarfs everything else), in the colour the transfer function gives.
    for (size_t b = 0; b < histogram.counts.size() && peak > 0.0; ++b) {
      const float v0 = float(histogram.lo + histogram.binWidth() * double(b)), v1 = v0 + float(histogram.binWidth());
      const float height = kPlotHeight * float(std::log1p(double(histogram.counts[b])) / peak);
      const Rgba c = tf.evaluate(0.5f * (v0 + v1));
      draw->AddRectFilled(ImVec2(xOf(v0), at.y + kPlotHeight - height), ImVec2(std::max(xOf(v1), xOf(v0) + 1.0f), at.y + kPlotHeight),
                          ImGui::GetColorU32(ImVec4(0.25f + 0.75f * c.r, 0.25f + 0.75f * c.g, 0.25f + 0.75f * c.b, 1.0f)));
    }
    // The opacity curve.
    constexpr int kCurvePoints = 128;
    ImVec2 curve[kCurvePoints];
    for (int i = 0; i < kCurvePoints; ++i) {
      const float v = lo + (hi - lo) * float(i) / float(kCurvePoints - 1);
      curve[i] = ImVec2(xOf(v), at.y + kPlotHeight * (1.0f - std::clamp(tf.evaluate(v).a, 0.0f, 1.0f)));
    }
    draw->AddPolyline(curve, kCurvePoints, IM_COL32(255, 255, 255, 230), 0, 1.5f);
    ImGui::Dummy(ImVec2(plotWidth, kPlotHeight));
    // The brush range: what the range brush takes.
    float rangeLo = brushLo, rangeHi = brushHi;
    ImGui::SetNextItemWidth(plotWidth);
    if (ImGui::DragFloatRange2("##range", &rangeLo, &rangeHi, (hi - lo) / 500.0f, lo, hi, "%.0f"))
      send(input::BrushRange{rangeLo, rangeHi});
    // The preset strip, wrapping to the panel's width.
    const auto names = session.presetNames();
    const float right = ImGui::GetCursorScreenPos().x + plotWidth;
    for (size_t p = 0; p < names.size(); ++p) {
      const float buttonWidth = ImGui::CalcTextSize(names[p].c_str()).x + 2.0f * ImGui::GetStyle().FramePadding.x;
      if (p > 0) {
        ImGui::SameLine();
        if (ImGui::GetItemRectMax().x + ImGui::GetStyle().ItemSpacing.x + buttonWidth > right) ImGui::NewLine();
      }
      const bool current = std::lround(session.presetPosition()) == long(p);
      if (current) ImGui::PushStyleColor(ImGuiCol_Button, ImVec4(0.8f, 0.45f, 0.1f, 1.0f));
      if (ImGui::Button(names[p].c_str())) send(input::Preset{double(p)});
      if (current) ImGui::PopStyleColor();
    }
    float position = float(session.presetPosition());
    ImGui::SetNextItemWidth(plotWidth);
    if (ImGui::SliderFloat("##strip", &position, 0.0f, float(names.size() - 1), "preset %.2f"))
      send(input::Blend{position});
  }
  const float bottom = ImGui::GetWindowPos().y + ImGui::GetWindowSize().y;
  ImGui::End();
  return bottom;
}

/// The help overlay: every tool, key and mouse action, from the tables the session's input
/// handling uses (ViewerSession::toolHelp, keyBindings, mouseHelp). It takes the main view's
/// width up to 760 pixels and its height, and scrolls where the view is too small to show it all.
void drawHelp(int width, int height, int toolbarHeight) {
  const ImVec2 size(std::min(float(width) - 16.0f, 760.0f), float(height) - 8.0f);
  ImGui::SetNextWindowPos(ImVec2((float(width) - size.x) / 2.0f, float(toolbarHeight) + 4.0f), ImGuiCond_Always);
  ImGui::SetNextWindowSize(size, ImGuiCond_Always);
  ImGui::SetNextWindowBgAlpha(0.94f);
  ImGui::SetNextWindowFocus();
  ImGui::Begin("help: F1 or ? closes it, the wheel scrolls it", nullptr,
               ImGuiWindowFlags_NoSavedSettings | ImGuiWindowFlags_NoCollapse | ImGuiWindowFlags_NoResize | ImGuiWindowFlags_NoMove);
  const auto section = [](const char* title, const std::vector<std::pair<std::string, std::string>>& rows) {
    ImGui::TextColored(ImVec4(1.0f, 0.6f, 0.2f, 1.0f), "%s", title);
    if (ImGui::BeginTable(title, 2)) {
      ImGui::TableSetupColumn("what", ImGuiTableColumnFlags_WidthFixed);
      ImGui::TableSetupColumn("does", ImGuiTableColumnFlags_WidthStretch);
      for (const auto& [what, does] : rows) {
        ImGui::TableNextRow();
        ImGui::TableNextColumn();
        ImGui::TextUnformatted(what.c_str());
        ImGui::TableNextColumn();
        ImGui::TextWrapped("%s", does.c_str());
      }
      ImGui::EndTable();
    }
  };
  std::vector<std::pair<std::string, std::string>> keys;
  for (const ViewerSession::KeyBinding& b : ViewerSession::keyBindings())
    keys.emplace_back(std::string(b.mods & input::kCtrl ? "ctrl+" : "") + b.key, b.does);
  section("tools", ViewerSession::toolHelp());
  section("keys", keys);
  section("mouse", ViewerSession::mouseHelp());
  ImGui::End();
}

}  // namespace

WindowLayout windowLayout(int width, int height) {
  const ImGuiStyle& style = ImGui::GetStyle();
  const float fontSize = ImGui::GetIO().Fonts->Fonts[0]->FontSize;
  WindowLayout layout;
  layout.width = width;
  layout.height = height;
  // Items flow left to right and start a new row where the next one would pass the right edge.
  const float right = float(width) - style.WindowPadding.x;
  float x = style.WindowPadding.x;
  const std::vector<ToolbarItem> items = toolbarItems();
  for (size_t i = 0; i < items.size(); ++i) {
    const float w = itemWidth(items[i]);
    if (i == 0 || x + w > right) {
      layout.toolbarRowStarts.push_back(i);
      x = style.WindowPadding.x;
    }
    x += w + style.ItemSpacing.x;
  }
  const float rowHeight = fontSize + 2.0f * style.FramePadding.y, rows = float(layout.toolbarRowStarts.size());
  layout.toolbarHeight = int(std::ceil(2.0f * style.WindowPadding.y + rows * rowHeight + (rows - 1.0f) * style.ItemSpacing.y));
  // Two status lines: the readout under the pointer, then the last message and the frame's time.
  layout.statusHeight = int(std::ceil(2.0f * kStatusPaddingY + 2.0f * fontSize + style.ItemSpacing.y));
  return layout;
}

void drawWidgets(ViewerSession& session, const WidgetSend& send, const WindowLayout& layout, const std::string& frameInfo,
                 const Panels& panels) {
  const int width = layout.width, height = layout.height, toolbarHeight = layout.toolbarHeight;
  const FrameTexture* second = panels.second;
  const FrameTexture* slice = panels.slice;
  const auto& instants = panels.instants;
  drawToolbar(session, send, layout);
  drawRulers(session, layout);
  const float transferBottom = drawTransferPanel(session, send, toolbarHeight);
  if (!session.snapshots().empty() && session.panelShown("snapshots")) {
    ImGui::SetNextWindowPos(ImVec2(4, transferBottom + 4), ImGuiCond_Always);
    ImGui::Begin("snapshots", nullptr, ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoSavedSettings);
    // Each: its thumbnail (click: fly back to it), its name (edit, Enter), and a close icon.
    const ImVec2 thumb(float(width) / 10.0f, float(height) / 10.0f);
    for (size_t s = 0; s < session.snapshots().size(); ++s) {
      ImGui::PushID(int(s));
      const FrameTexture* picture = panels.snapshots && s < panels.snapshots->size() ? (*panels.snapshots)[s].get() : nullptr;
      if (picture && picture->id ? ImGui::ImageButton(picture->handle(), thumb) : ImGui::Button("view", thumb))
        send(input::RestoreSnapshot{int(s)});
      ImGui::SameLine();
      ImGui::BeginGroup();
      char name[64];
      std::snprintf(name, sizeof name, "%s", session.snapshots()[s].name.c_str());
      ImGui::SetNextItemWidth(120.0f);
      if (ImGui::InputText("##name", name, sizeof name, ImGuiInputTextFlags_EnterReturnsTrue) && name[0])
        send(input::RenameSnapshot{int(s), name});
      if (ImGui::SmallButton("x")) send(input::ForgetSnapshot{int(s)});
      ImGui::EndGroup();
      ImGui::PopID();
    }
    ImGui::End();
  }

  // The second view, top right, a third of the main view: what was erased, or the selections.
  if (second && second->id) {
    const float w = float(width) / 3.0f, h = float(height) / 3.0f;
    const ImVec2 at(float(width) - w - 6.0f, float(toolbarHeight) + 6.0f);
    ImDrawList* draw = ImGui::GetForegroundDrawList();
    draw->AddRectFilled(at, ImVec2(at.x + w, at.y + h), IM_COL32(0, 0, 0, 255));
    draw->AddImage(second->handle(), at, ImVec2(at.x + w, at.y + h));
    draw->AddRect(at, ImVec2(at.x + w, at.y + h), IM_COL32(200, 200, 200, 255));
    draw->AddText(ImVec2(at.x + 4, at.y + 2), IM_COL32(220, 220, 220, 255), session.secondView().c_str());
  }

  // Temporal instances: before and after the last automatic transition; click one to jump
  // there, drag the slider to move between them.
  if (instants.first && instants.first->id && instants.second->id && session.panelShown("before-after")) {
    const ImVec2 thumb(float(width) / 8.0f, float(height) / 8.0f);
    ImGui::SetNextWindowPos(ImVec2(float(width) / 2.0f - thumb.x - 12.0f, float(toolbarHeight + height) - thumb.y - 44.0f));
    ImGui::Begin("before / after", nullptr, ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoSavedSettings |
                                                ImGuiWindowFlags_NoTitleBar);
    const auto moveTo = [&](double u) { send(input::Instant{u}); };
    if (ImGui::ImageButton(instants.first->handle(), thumb)) moveTo(0.0);
    ImGui::SameLine();
    if (ImGui::ImageButton(instants.second->handle(), thumb)) moveTo(1.0);
    float between = float(session.instantPosition());
    ImGui::SetNextItemWidth(2.0f * thumb.x + 16.0f);
    if (ImGui::SliderFloat("##between", &between, 0.0f, 1.0f, "before %.2f after")) moveTo(between);
    ImGui::End();
  }

  // The slice view, bottom left, half the main view's height: the plane through the lens' focus.
  if (slice && slice->id) {
    const float side = float(height) / 2.0f;
    const ImVec2 at(6.0f, float(toolbarHeight + height) - side - 6.0f);
    ImDrawList* draw = ImGui::GetForegroundDrawList();
    draw->AddImage(slice->handle(), at, ImVec2(at.x + side, at.y + side));
    draw->AddRect(at, ImVec2(at.x + side, at.y + side), IM_COL32(200, 200, 200, 255));
    draw->AddLine(ImVec2(at.x + side / 2 - 6, at.y + side / 2), ImVec2(at.x + side / 2 + 6, at.y + side / 2), IM_COL32(255, 60, 60, 255));
    draw->AddLine(ImVec2(at.x + side / 2, at.y + side / 2 - 6), ImVec2(at.x + side / 2, at.y + side / 2 + 6), IM_COL32(255, 60, 60, 255));
    draw->AddText(ImVec2(at.x + 4, at.y + 2), IM_COL32(220, 220, 220, 255), "slice");
  }

  // The object the camera is locked on, framed in red even where other items hide it.
  if (const auto& box = session.locked()) {
    ImVec2 lo(1e9f, 1e9f), hi(-1e9f, -1e9f);
    for (int corner = 0; corner < 8; ++corner) {
      const openvdb::Vec3d p((corner & 1) ? box->max().x() : box->min().x(), (corner & 2) ? box->max().y() : box->min().y(),
                             (corner & 4) ? box->max().z() : box->min().z());
      const openvdb::Vec2d at = session.camera().project(p, width, height);
      lo = ImVec2(std::min(lo.x, float(at.x())), std::min(lo.y, float(at.y()) + toolbarHeight));
      hi = ImVec2(std::max(hi.x, float(at.x())), std::max(hi.y, float(at.y()) + toolbarHeight));
    }
    ImGui::GetForegroundDrawList()->AddRect(lo, hi, IM_COL32(230, 30, 30, 255), 0.0f, 0, 2.0f);
  }

  // The overview: the whole volume from the opening view, one-eighth of the main view, bottom right.
  if (const FrameTexture* overview = panels.overview;
      overview && overview->id && session.panelShown("overview") && !session.helpShown()) {
    const float w = float(width) / 8.0f, h = float(height) / 8.0f;
    const ImVec2 at(float(width) - w - 6.0f, float(toolbarHeight + height) - h - 6.0f);
    ImDrawList* draw = ImGui::GetForegroundDrawList();
    draw->AddImage(overview->handle(), at, ImVec2(at.x + w, at.y + h));
    draw->AddRect(at, ImVec2(at.x + w, at.y + h), IM_COL32(200, 200, 200, 255));
  }

  if (session.helpShown()) drawHelp(width, height, toolbarHeight);  // over every panel

  ImGui::SetNextWindowPos(ImVec2(0, float(toolbarHeight + height)));
  ImGui::SetNextWindowSize(ImVec2(float(width), float(layout.statusHeight)));
  ImGui::PushStyleVar(ImGuiStyleVar_WindowPadding, ImVec2(ImGui::GetStyle().WindowPadding.x, kStatusPaddingY));
  ImGui::Begin("status", nullptr, ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoSavedSettings);
  ImGui::TextUnformatted(session.status().c_str());
  // The frame's time at the right end of the second line, the message before it (cut short
  // where a narrow window cannot hold both).
  const float infoWidth = ImGui::CalcTextSize(frameInfo.c_str()).x;
  const float infoAt = std::max(ImGui::GetCursorPosX(), ImGui::GetWindowContentRegionMax().x - infoWidth);
  ImGui::PushClipRect(ImGui::GetCursorScreenPos(), ImVec2(ImGui::GetWindowPos().x + infoAt - 12.0f, ImGui::GetWindowPos().y + float(layout.statusHeight)), true);
  ImGui::TextUnformatted(session.message().c_str());
  ImGui::PopClipRect();
  ImGui::SameLine(infoAt);
  ImGui::TextUnformatted(frameInfo.c_str());
  ImGui::End();
  ImGui::PopStyleVar();
}

}  // namespace voxlens
